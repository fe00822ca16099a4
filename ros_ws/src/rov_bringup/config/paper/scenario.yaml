name: paper
description: 'Cleaning campaign on a monopile: hold surge -0.10 m inside [-0.15, -0.08]
  m while climbing from 20 m to 5 m at 0.06 m/s; JONSWAP Hs 1.8 m / Tp 6.75 s short-crested
  waves, 0.2 m/s current from the North-West, 35 m tether, 150 N water jet from t
  = 20 s, 15 Hz noisy feedback.'
duration_s: 250.0
seed: 2024
timing:
  sample_rate_hz: 15.0
  physics_step_s: 0.016666666666666666
environment:
  gravity_m_s2: 9.82
  rho_kg_m3: 1000.0
  water_depth_m: 50.0
vehicle:
  mass_kg: 133.94
  added_mass_kg:
  - 123.42
  - 123.42
  - 311.8
  inertia_kg_m2:
  - 19.97
  - 20.53
  - 30.08
  added_inertia_kg_m2:
  - 133.94
  - 133.94
  - 133.94
  volume_m3: 0.134
  cob_above_com_m: 0.012
  dimensions_m:
  - 0.46
  - 0.58
  - 0.38
  damping_linear:
  - 31.17
  - 31.17
  - 371.3
  - 0.0
  - 0.0
  - 0.0
  damping_quadratic:
  - 189.5
  - 189.5
  - 900.1
  - 237.9
  - 237.9
  - 237.9
  damping_cubic:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  tether_attachment_body_m:
  - -0.23
  - 0.0
  - -0.19
initial:
  eta:
  - -0.2
  - 0.0
  - 20.0
  - 0.0
  - 0.0
  - 0.0
  nu:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
waves:
  enabled: true
  hs_m: 1.8
  tp_s: 6.75
  gamma: 3.3
  main_direction_rad: -0.7854
  spreading_s: 2.0
  n_frequencies: 40
  n_directions: 9
  omega_min_over_peak: 0.5
  omega_max_over_peak: 4.0
  sigma_a: 0.07
  sigma_b: 0.09
current:
  enabled: true
  speed_m_s: 0.2
  from_direction_rad: -0.7854
tether:
  enabled: true
  length_m: 35.0
  diameter_m: 0.033
  submerged_mass_per_m_kg: 0.043
  youngs_modulus_pa: 64000000000.0
  normal_drag_coefficient: 1.2
  tangential_drag_coefficient: 0.01
  damping_n_s_m: 100.0
  topside_ned_m:
  - -20.0
  - 0.0
  - 0.0
  normal_added_mass_coefficient: 1.0
  tangential_added_mass_coefficient: 0.0
  n_segments: 8
  ea_scale: 1.0
  moordyn_step_s: 0.001
  cfl: 0.18
  time_scheme: RK4
  ic_max_time_s: 60.0
  ic_threshold: 0.001
  spinup_s: 20.0
  water_kinematics_period_s: 0.06666666666666667
jet:
  enabled: true
  force_n: 150.0
  on_time_s: 20.0
sensors:
  rate_hz: 15.0
  position_sigma_m: 0.003
  depth_sigma_m: 0.005
  roll_pitch_sigma_rad: 0.002
  yaw_sigma_rad: 0.005
  linear_velocity_sigma_m_s: 0.003
  angular_rate_sigma_rad_s: 0.001
  linear_acceleration_sigma_m_s2: 0.01
reference:
  surge_m: -0.1
  sway_m: 0.0
  start_depth_m: 20.0
  end_depth_m: 5.0
  heave_speed_m_s: 0.06
  attitude_rad:
  - 0.0
  - 0.0
  - 0.0
control:
  mode: cbf
  surge_model:
    mass_kg: 257.36
    drag_linear_n_s_m: 31.17
    drag_quadratic_n_s2_m2: 189.5
  observer:
    a_per_s: 10.0
    b_per_s: 10.0
    input: applied
    acceleration_source: imu
  nominal:
    kp: 10.0
    kd: 3.17
  cbf:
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
  thrust_limits:
  - 500.0
  - 500.0
  - 500.0
  - 100.0
  - 100.0
  - 100.0
