# Real drones for launch/real_drones.launch.py (docs/real_drones.md).
# One entry per drone, in the order of team.initial_positions (drone 1 first).
drones:
  - pose: /cf1/pose           # geometry_msgs/PoseStamped in the world frame [m]
    cmd_vel: /cf1/cmd_vel     # where this drone's velocity command goes
  - pose: /cf2/pose
    cmd_vel: /cf2/cmd_vel
  - pose: /cf3/pose
    cmd_vel: /cf3/cmd_vel
pose_qos:                     # QoS of the pose subscriptions (qos_overrides on every node)
  reliability: best_effort    # best_effort matches reliable and best-effort publishers
  durability: volatile        # volatile matches volatile and transient-local publishers
  depth: 1
