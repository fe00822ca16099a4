# Fig. 2(a): open-loop disturbance estimate of a 150 N water-jet step switched on at 5 s; vehicle
# at 10 m depth; no waves, current or tether. The estimate is not fed back (mode
# observer_open_loop): the vehicle holds station with the PD + sliding-mode law alone.
base: paper.yaml
name: fig2a_observer_step
description: Observer open loop, 150 N jet step at 5 s, 10 m depth, no other disturbance.
duration_s: 10.0
initial: {eta: [-0.1, 0.0, 10.0, 0.0, 0.0, 0.0]}
waves: {enabled: false}
current: {enabled: false}
tether: {enabled: false}
jet: {enabled: true, on_time_s: 5.0}
reference: {start_depth_m: 10.0, end_depth_m: 10.0}
control: {mode: observer_open_loop}
