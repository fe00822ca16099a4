/**:
  ros__parameters:
    time_mode: lockstep
    band_m: [-0.15, -0.08]
    wrench_limits: [500.0, 500.0, 500.0, 100.0, 100.0, 100.0]
    startup_topics: ['/sim/ground_truth:1:2', '/sim/ground_truth/accel:1:2', '/sim/disturbance/total:1:1',
      '/sim/disturbance/waves:1:1', '/sim/disturbance/tether:1:1', '/sim/disturbance/current:1:1',
      '/sim/disturbance/jet:1:1', '/sim/status:1:1', '/sim/wrench_achieved:1:1', '/sim/scene:1:1',
      '/sim/clearance:1:1', '/rov/odometry:1:5', '/rov/imu:1:2', '/rov/reference:1:2',
      '/rov/disturbance_estimate:1:2', '/rov/wrench_nominal:1:2', '/rov/wrench:1:3',
      '/rov/cbf/state:1:1']
