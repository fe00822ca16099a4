/**:
  ros__parameters: {time_mode: lockstep, use_sim_time: true}
