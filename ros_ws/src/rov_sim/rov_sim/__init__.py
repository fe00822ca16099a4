"""rov_sim package."""
