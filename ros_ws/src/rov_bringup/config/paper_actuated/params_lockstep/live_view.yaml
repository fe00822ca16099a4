/**:
  ros__parameters:
    topics: [/clock, /sim/ground_truth, /sim/ground_truth/accel, /sim/disturbance/total,
      /sim/disturbance/waves, /sim/disturbance/tether, /sim/disturbance/current, /sim/disturbance/jet,
      /sim/status, /sim/wrench_achieved, /sim/scene, /sim/clearance, /rov/odometry,
      /rov/imu, /rov/reference, /rov/disturbance_estimate, /rov/wrench_nominal, /rov/wrench,
      /rov/cbf/state, /diagnostics, /rosout]
    use_sim_time: true
