/**:
  ros__parameters: {time_mode: realtime}
