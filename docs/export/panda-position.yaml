# rise-pso export (ros2-control): the position gains of panda-position-torque.json (tuned by rise-pso 0.1.0).
# For ros2_controllers 6.9.0 (rolling, commit 94e74de, 2026-08-18): joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml.
# Effort command interface: tau = p (q_d - q) + d (qdot_d - qdot) + ff_velocity_scale qdot_d
# (ff_velocity_scale = -kv: MuJoCo's position servo, kp (q_d - q) - kv qdot), clamped to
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
        p: 3549.8686934038947
        i: 0.0
        d: 190.75711511472062
        ff_velocity_scale: -190.75711511472062
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint2":
        p: 2643.3015608931846
        i: 0.0
        d: 63.43726923002247
        ff_velocity_scale: -63.43726923002247
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint3":
        p: 3182.722417272646
        i: 0.0
        d: 187.36745958345347
        ff_velocity_scale: -187.36745958345347
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint4":
        p: 2775.572419244843
        i: 0.0
        d: 97.48161286456006
        ff_velocity_scale: -97.48161286456006
        u_clamp_max: 87.0
        u_clamp_min: -87.0
      "joint5":
        p: 3184.2404878762454
        i: 0.0
        d: 250.31311183943203
        ff_velocity_scale: -250.31311183943203
        u_clamp_max: 12.0
        u_clamp_min: -12.0
      "joint6":
        p: 2427.6510017397813
        i: 0.0
        d: 293.4455019913018
        ff_velocity_scale: -293.4455019913018
        u_clamp_max: 12.0
        u_clamp_min: -12.0
      "joint7":
        p: 3309.2325400652103
        i: 0.0
        d: 96.38008274329803
        ff_velocity_scale: -96.38008274329803
        u_clamp_max: 12.0
        u_clamp_min: -12.0
