# A building pair with a courtyard, on the paper's drone field, altitude, cells, angles and
# three drones (m = 1.5e7, so a run takes as long as the paper's).
# building_pair.png (100 x 100 pixels, 8-bit grayscale, north up: one pixel per target cell):
#   two footprints of weight 1 (255), x in [-0.8, -0.2] and [0.2, 0.8], y in [-0.5, 0.5];
#   the courtyard between them, x in [-0.2, 0.2], y in [-0.3, 0.3], of weight 77 / 255 = 0.30;
#   0 elsewhere. Drawn cell by cell (a cell belongs to a rectangle when its centre is inside).
# ROS 2 parameter-file format: "/**" applies the parameters to every node of the mission.
# Angles are in degrees (YAML has no pi); lengths in metres, speeds in m/s, time in seconds.
/**:
  ros__parameters:
    team:
      # x1, y1, x2, y2, ... on the drone plane; n = len / 2
      initial_positions: [1.0, 0.2, -1.0, -0.2, 0.0, 0.5]
      altitude: 1.0                  # z_c, common flight height
      velocity_min: [-0.5, -0.5]     # input box U, lower corner
      velocity_max: [0.5, 0.5]       # input box U, upper corner
    drone_field:                     # P and its compression squares A_k
      x_range: [-1.5, 1.5]
      y_range: [-1.5, 1.5]
      cell: 0.03
    target:                          # virtual field B x Theta_h x Theta_v
      x_range: [-1.0, 1.0]
      y_range: [-1.0, 1.0]
      z_range: [0.0, 0.5]
      cell_xy: 0.02
      cell_z: 0.1
      theta_h_range_deg: [-180.0, 180.0]
      theta_v_range_deg: [60.0, 90.0]
      cell_theta_h_deg: 6.0
      cell_theta_v_deg: 6.0
      initial_importance: 1.0        # phi_j(t0) for every cell
      importance_map: building_pair.png   # next to this file; see the top
    coverage:
      sigma: 0.1                     # width of the performance function h (1)
      delta: 5.0                     # importance decay rate (2)
      gamma: 0.1                     # target value of I_i
      a: 5.0                         # gain of alpha(b) = a b
      epsilon: 0.03                  # input penalty in the QP (7); here the weight of u_nom against the row
      model: compressed              # or "exact": phi on all 1.5e7 cells, controller (5)
      nominal: ahead                 # u_nom along the heading whose path ahead passes the most importance
      nominal_gain: 10.0             # u_nom = gain (target - p) [1/s]
      nominal_speed: 0.7             # cap on |u_nom| [m/s]; the box still bounds u
      nominal_horizon: 1.0           # looks speed * horizon ahead; importance d away counts exp(-d / (speed horizon)) [s]
    safety:
      collision_distance: 0.5        # d_ca
      collision_margin: 0.0          # the barrier keeps d_ca + this (late, noisy poses: docs/design.md section 4)
      barrier_gain: 5.0              # beta(b) = barrier_gain * b; barrier_gain * dt <= 1
      collision_mode: all_within_radius   # or "nearest" (the paper's (8))
      sensing_radius: 1.0            # neighbours considered in all_within_radius mode
      geofence_margin: 0.0           # keep this far inside every wall of P (0: P itself)
    control:
      dt: 0.1                        # control and integration period
      duration: 40.0                 # mission length
      solver: active_set             # daqp | quadprog | cvxopt | osqp | active_set (compiled: the fastest)
    ros:                             # the ROS 2 graph (the offline simulator only checks them)
      timing: lock_step              # or free_running (real drones: timers on the latest inputs)
      command_type: twist            # free_running cmd_vel: geometry_msgs/Twist, or twist_stamped (lock_step: always stamped)
      controller_input: psi          # psi to every controller, or sums: each drone its own (traffic grows with n, not the field)
      pose_topics: per_drone         # lock-step poses: per_drone (one topic a drone, as real drones) or team (one PoseArray a round)
      command_topics: per_drone      # lock-step commands: per_drone (each drone's cmd_vel, as real drones) or team (one message a round per controller process)
      drone_namespace: drone{id}     # /drone1/pose, /drone1/cmd_vel, ...
      input_timeout: 0.5             # free_running: stale controller inputs -> zero command [s]
      command_timeout: 0.5           # free_running: simulator holds a drone without commands [s]
      lockstep_timeout: 10.0         # lock_step: wall seconds to wait for a missing command
      pace: 0.0                      # lock_step: real-time factor of the simulator (0: as fast as the nodes answer)
      emulator:                      # free_running simulator: drones as real ones behave (all 0: p' = u, poses on time)
        time_constant: 0.0           # first-order lag of the velocity tracking [s]
        latency: 0.0                 # a pose is published this long after it was true [s]
        jitter: 0.0                  # plus a uniform extra delay in [0, jitter): reorders poses [s]
        noise: 0.0                   # standard deviation of each pose coordinate [m]
        drop: 0.0                    # probability that a pose is lost
        clock_offset: 0.0            # the drones' clock minus the graph's, in pose stamps [s]
        pose_period: 0.1             # a pose of every drone this often [s]
        seed: 0                      # of the noise, drops and jitter
      visualization_period: 0.5      # RViz map and markers, every this many mission seconds
      checkpoint_path: ""            # importance node: checkpoint file for psi ("" for none)
      checkpoint_period: 1.0         # checkpoint every this many mission seconds and on shutdown
