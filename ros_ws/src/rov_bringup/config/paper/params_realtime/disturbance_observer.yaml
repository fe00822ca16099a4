/**:
  ros__parameters:
    control:
      observer: {a_per_s: 10.0, b_per_s: 10.0, input: applied, acceleration_source: imu}
      surge_model: {mass_kg: 257.36, drag_linear_n_s_m: 31.17, drag_quadratic_n_s2_m2: 189.5}
    timing: {sample_rate_hz: 15.0}
    environment: {gravity_m_s2: 9.82}
