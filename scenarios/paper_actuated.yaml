# The paper's case with realistic actuation (docs/model_actuation.md, docs/decisions.md D18):
# the default vectored 8-thruster layout with allocation, first-order thruster lag of 0.15 s,
# and one sample (1/15 s) of measurement latency. Everything else is the paper's scenario.
base: paper.yaml
name: paper_actuated
description: >
  Paper case (Tab. II-V, Section V) with thrusters (0.15 s lag, allocation, 500 N surge limit)
  and one sample of measurement latency.
actuation:
  model: thrusters
  time_constant_s: 0.15
  measurement_delay_s: 0.06666666666666667
control:
  # The observer is fed the thrust the vehicle received, modelled from the applied commands with
  # the plant's lag and latency (docs/model_cbf_sampled.md, observer input); with the applied
  # command itself the estimate absorbs the lag error F - u (RMS error 219 N instead of 9 N).
  observer:
    input: modelled_thrust
    actuator_time_constant_s: 0.15
    actuation_delay_s: 0.06666666666666667   # measurement latency + command latency (0)
  # The paper's filter (formulation: paper) stays the default; scripts/compare_filters.py runs
  # both. The sampled-data filter's model of the actuation matches the plant's.
  sampled_cbf:
    actuator_time_constant_s: 0.15
    measurement_delay_s: 0.06666666666666667
