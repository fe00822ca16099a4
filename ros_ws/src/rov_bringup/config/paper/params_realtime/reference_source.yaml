/**:
  ros__parameters:
    reference:
      surge_m: -0.1
      sway_m: 0.0
      start_depth_m: 20.0
      end_depth_m: 5.0
      heave_speed_m_s: 0.06
      attitude_rad: [0.0, 0.0, 0.0]
