/**:
  ros__parameters:
    control:
      mode: cbf
      thrust_limits: [500.0, 500.0, 500.0, 100.0, 100.0, 100.0]
      cbf: {delta_1_m: -0.08, delta_2_m: -0.15, t1_s: 0.01, t2_s: 0.4, t3_s: 0.01,
        t4_s: 0.4, k1: 0.01, k2: 25.0, k3: 100.0, gamma0: 1.0}
      sampled_cbf:
        face_north_m: 0.23
        hull_dimensions_m: [0.46, 0.58, 0.38]
        position_noise_m: 0.003
        velocity_noise_m_s: 0.003
      observer: {a_per_s: 10.0, b_per_s: 10.0, input: applied, acceleration_source: imu}
      surge_model: {mass_kg: 257.36, drag_linear_n_s_m: 31.17, drag_quadratic_n_s2_m2: 189.5}
    timing: {sample_rate_hz: 15.0}
    use_sim_time: true
