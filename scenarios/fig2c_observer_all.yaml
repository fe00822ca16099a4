# Fig. 2(c): open-loop disturbance estimate under waves (Hs = 2 m as in Fig. 2b), tether,
# 0.1 m/s current and the water jet switched on at 20 s; vehicle at 10 m depth.
base: paper.yaml
name: fig2c_observer_all
description: Observer open loop, waves Hs 2 m + tether + 0.1 m/s current + jet at 20 s, 10 m depth.
duration_s: 40.0
initial: {eta: [-0.1, 0.0, 10.0, 0.0, 0.0, 0.0]}
waves: {enabled: true, hs_m: 2.0}
current: {enabled: true, speed_m_s: 0.1}
tether: {enabled: true}
jet: {enabled: true, on_time_s: 20.0}
reference: {start_depth_m: 10.0, end_depth_m: 10.0}
control: {mode: observer_open_loop}
