# Parameters of angle_sensor_sim in the leveling stack (leveling.launch.xml); every other
# parameter keeps its default (docs/rig.md).
/**:
  ros__parameters:
    rate_hz: 20.0              # /rig/inclination output rate, Hz (the inclinometer spec)
    noise_std_deg: 0.03        # white noise per sample, deg
    seed: 0
