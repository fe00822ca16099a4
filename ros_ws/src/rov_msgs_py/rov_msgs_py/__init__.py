"""rov_msgs_py package."""
