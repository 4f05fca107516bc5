# Parameters of cable_rig_sim in the leveling stack (leveling.launch.xml); every other
# parameter keeps its default (docs/rig.md). The launch file sets the payload and the start
# tilt from its arguments after this file, so those win.
/**:
  ros__parameters:
    publish_clock: true        # the rig is the stack's clock (simulated time)
    real_time_factor: 1.0      # simulated s per wall s
    imu_rate_hz: 100.0         # /rig/imu and physics steps, Hz (simulated)
    diagnostics_period_s: 1.0
    seed: 0
