# The configuration the project recommends for a vehicle, and the one the fault campaign
# (scripts/fault_campaign.py) judges: the paper's case with realistic actuation (paper_actuated:
# thrusters with 0.15 s lag, one sample of latency, the observer fed the modelled thrust) and the
# sampled-data adaptive CBF (docs/model_cbf_sampled.md), whose guarantee holds with the sampling,
# the thrust limit, the lag and the latency; the paper's filter as published does not
# (docs/stress.md).
base: paper_actuated.yaml
name: vehicle
description: >
  Paper case with thrusters (0.15 s lag, allocation, 500 N surge limit), one sample of
  measurement latency and the sampled-data adaptive CBF safety filter.
control:
  cbf:
    formulation: sampled
