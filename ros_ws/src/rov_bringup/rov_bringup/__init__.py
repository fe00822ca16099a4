"""rov_bringup: starts and evaluates the system (scenarios, launcher, in-process loop, results)."""
