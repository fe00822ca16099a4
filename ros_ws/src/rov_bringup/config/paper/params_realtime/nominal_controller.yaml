/**:
  ros__parameters:
    control:
      mode: cbf
      thrust_limits: [500.0, 500.0, 500.0, 100.0, 100.0, 100.0]
      nominal: {kp: 10.0, kd: 3.17}
      surge_model: {mass_kg: 257.36, drag_linear_n_s_m: 31.17, drag_quadratic_n_s2_m2: 189.5}
    timing: {sample_rate_hz: 15.0}
