"""cable_rig_sim package."""
