# The paper's case (docs/decisions.md, paper case; paper Section V, Tab. II-V).
name: paper
description: >-
  Cleaning campaign on a monopile: hold surge -0.10 m inside [-0.15, -0.08] m while climbing from
  20 m to 5 m at 0.06 m/s; JONSWAP Hs 1.8 m / Tp 6.75 s short-crested waves, 0.2 m/s current from
  the North-West, 35 m tether, 150 N water jet from t = 20 s, 15 Hz noisy feedback.
duration_s: 250.0
seed: 2024

timing:
  sample_rate_hz: 15.0        # control and sensor rate (paper Section V)
  physics_step_s: 0.016666666666666666   # RK4 step of the plant: 4 sub-steps per sample

environment:
  gravity_m_s2: 9.82          # Tab. III
  rho_kg_m3: 1000.0           # Tab. III
  water_depth_m: 50.0         # Tab. II, d

vehicle:                      # ACOMAR, Tab. III / IV (docs/decisions.md D1, 6.2)
  mass_kg: 133.94
  added_mass_kg: [123.42, 123.42, 311.80]
  inertia_kg_m2: [19.97, 20.53, 30.08]
  added_inertia_kg_m2: [133.94, 133.94, 133.94]   # printed as "133.94 kg": copy error, kept as kg m^2
  volume_m3: 0.134
  cob_above_com_m: 0.012
  dimensions_m: [0.46, 0.58, 0.38]                # L, W, H
  damping_linear: [31.17, 31.17, 371.3, 0.0, 0.0, 0.0]
  damping_quadratic: [189.5, 189.5, 900.1, 237.9, 237.9, 237.9]
  damping_cubic: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  tether_attachment_body_m: [-0.23, 0.0, -0.19]   # top of the rear face

initial:
  eta: [-0.2, 0.0, 20.0, 0.0, 0.0, 0.0]
  nu: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

waves:                        # docs/decisions.md D11
  enabled: true
  hs_m: 1.8
  tp_s: 6.75
  gamma: 3.3
  main_direction_rad: -0.7854
  spreading_s: 2.0
  n_frequencies: 40
  n_directions: 9
  omega_min_over_peak: 0.5    # band [0.5, 4] x 2 pi / Tp holds 99.7 % of m0 (docs/model_waves.md)
  omega_max_over_peak: 4.0
  sigma_a: 0.07               # JONSWAP peak widths (Hasselmann et al. 1973)
  sigma_b: 0.09

current:                      # docs/decisions.md D12, eq. (4)
  enabled: true
  speed_m_s: 0.2
  from_direction_rad: -0.7854  # coming from the North-West, flowing to the South-East

tether:                       # Tab. II, docs/decisions.md D13
  enabled: true
  length_m: 35.0
  diameter_m: 0.033
  submerged_mass_per_m_kg: 0.043
  youngs_modulus_pa: 6.4e10
  normal_drag_coefficient: 1.2
  tangential_drag_coefficient: 0.01
  damping_n_s_m: 100.0
  topside_ned_m: [-20.0, 0.0, 0.0]
  normal_added_mass_coefficient: 1.0      # not in the paper: DNV-RP-C205 cylinder value
  tangential_added_mass_coefficient: 0.0
  # Fidelity settings (docs/model_tether.md, scripts/tether_convergence.py)
  n_segments: 8
  ea_scale: 1.0               # axial softening of EA (1 = Tab. II stiffness)
  moordyn_step_s: 1.0e-3      # MoorDyn dtM, capped by cfl x axial period
  cfl: 0.18                   # RK4; RK2 needs <= 0.035 at full EA
  time_scheme: RK4
  ic_max_time_s: 60.0
  ic_threshold: 1.0e-3
  spinup_s: 20.0
  water_kinematics_period_s: 0.06666666666666667   # node wave kinematics re-evaluated at 15 Hz

jet:                          # docs/decisions.md D14
  enabled: true
  force_n: 150.0
  on_time_s: 20.0

sensors:                      # docs/decisions.md D15 (1-sigma per sample)
  rate_hz: 15.0
  position_sigma_m: 0.003
  depth_sigma_m: 0.005
  roll_pitch_sigma_rad: 0.002
  yaw_sigma_rad: 0.005
  linear_velocity_sigma_m_s: 0.003
  angular_rate_sigma_rad_s: 0.001
  linear_acceleration_sigma_m_s2: 0.01

reference:                    # Section V
  surge_m: -0.1
  sway_m: 0.0
  start_depth_m: 20.0
  end_depth_m: 5.0
  heave_speed_m_s: 0.06
  attitude_rad: [0.0, 0.0, 0.0]

control:
  mode: cbf                   # cbf | nominal | observer_open_loop
  surge_model:                # control design model (5)-(6): m + m_a,x and Tab. IV surge drag
    mass_kg: 257.36
    drag_linear_n_s_m: 31.17
    drag_quadratic_n_s2_m2: 189.5
  observer:                   # eq. (7), docs/decisions.md D6-6.8
    a_per_s: 10.0
    b_per_s: 10.0
    input: applied
    acceleration_source: imu
  nominal:                    # eq. (15), (17), Tab. V
    kp: 10.0
    kd: 3.17
  cbf:                        # eq. (18)-(25), Tab. V
    delta_1_m: -0.08
    delta_2_m: -0.15
    t1_s: 0.01
    t2_s: 0.4
    t3_s: 0.01
    t4_s: 0.4
    k1: 0.01
    k2: 25.0
    k3: 100.0
    gamma0: 1.0
  thrust_limits: [500.0, 500.0, 500.0, 100.0, 100.0, 100.0]   # docs/decisions.md D16, N and N m
