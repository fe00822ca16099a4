# Fig. 2(b): open-loop disturbance estimate in waves of Hs = 2 m, estimate initialised at 0 while
# the true surge disturbance is non-zero; vehicle at 10 m depth; no current, tether or jet.
base: paper.yaml
name: fig2b_observer_waves
description: Observer open loop in Hs 2 m waves from a zero initial estimate, 10 m depth.
duration_s: 20.0
# Chosen so that the true surge disturbance at t = 0 is about 51 N, as in the paper's Fig. 2(b).
seed: 112
initial: {eta: [-0.1, 0.0, 10.0, 0.0, 0.0, 0.0]}
waves: {enabled: true, hs_m: 2.0}
current: {enabled: false}
tether: {enabled: false}
jet: {enabled: false}
reference: {start_depth_m: 10.0, end_depth_m: 10.0}
control: {mode: observer_open_loop}
