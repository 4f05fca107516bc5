# Parameters of leveling_controller in the leveling stack (leveling.launch.xml); every other
# parameter keeps its default (docs/controller.md). The launch file sets network, model_path,
# enabled and use_sim_time from its arguments after this file, so those win.
/**:
  ros__parameters:
    rate_hz: 50.0              # control rate, Hz
    joint_timeout_s: 0.5       # older unit positions count as missing (HOLD), s
    diagnostics_period_s: 1.0
