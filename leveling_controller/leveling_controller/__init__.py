"""leveling_controller package."""
