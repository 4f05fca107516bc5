"""angle_sensor_sim package."""
