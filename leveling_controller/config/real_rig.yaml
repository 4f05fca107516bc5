# leveling_controller on a real rig (real_rig.launch.xml), after leveling_controller.yaml:
# the conventions of a ros2_control forward command controller (docs/controller.md).
/**:
  ros__parameters:
    use_sim_time: false
    release: none                       # a forward controller rejects an empty command
    command_keepalive_s: 0.0            # it holds the last command: send each target once
    command_joints: [unit_x, unit_y]    # its configured joints, in its order
    joint_names: [unit_x, unit_y]       # the units' names in /joint_states: [x, y]
    imu_mount_rpy_deg: [0.0, 0.0, 0.0]  # with input imu: the IMU frame on the table, deg
    table_half_size_m: [0.5, 0.3]       # the worktable's half length and half width, m
