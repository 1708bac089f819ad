# rise-pso export (ros2-control): the pd gains of panda-pd-torque.json (tuned by rise-pso 0.1.0).
# For ros2_controllers 6.9.0 (rolling, commit 94e74de, 2026-08-18): joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml.
# Effort command interface: tau = p (q_d - q) + d (qdot_d - qdot), clamped to
# [u_clamp_min, u_clamp_max], once per update at update_rate = 1/0.002 s.
controller_manager:
  ros__parameters:
    update_rate: 500
    joint_trajectory_controller:
      type: joint_trajectory_controller/JointTrajectoryController

joint_trajectory_controller:
  ros__parameters:
    joints:
      - "joint1"
      - "joint2"
      - "joint3"
      - "joint4"
      - "joint5"
      - "joint6"
      - "joint7"
    command_interfaces:
      - effort
    state_interfaces:
      - position
      - velocity
    gains:
      "joint1":
        p: 639.9661914937651
        i: 0.0
        d: 52.27279696280626
        ff_velocity_scale: 0.0
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint2":
        p: 935.3057322290167
        i: 0.0
        d: 32.55736674756025
        ff_velocity_scale: 0.0
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint3":
        p: 682.0913927665232
        i: 0.0
        d: 31.487758108612937
        ff_velocity_scale: 0.0
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint4":
        p: 823.5027542603337
        i: 0.0
        d: 31.42704156666593
        ff_velocity_scale: 0.0
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint5":
        p: 501.45825875515476
        i: 0.0
        d: 61.03049379711983
        ff_velocity_scale: 0.0
        u_clamp_max: 12.0
        u_clamp_min: -12.0
      "joint6":
        p: 848.2964605896077
        i: 0.0
        d: 48.42509713232365
        ff_velocity_scale: 0.0
        u_clamp_max: 12.0
        u_clamp_min: -12.0
      "joint7":
        p: 668.6757162122196
        i: 0.0
        d: 67.40207031036066
        ff_velocity_scale: 0.0
        u_clamp_max: 12.0
        u_clamp_min: -12.0
