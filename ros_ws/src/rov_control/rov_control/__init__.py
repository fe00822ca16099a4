"""rov_control package."""
