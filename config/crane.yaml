# cdpc_ros: the default crane, read by every node (ros2 run ... --ros-args --params-file crane.yaml).
# A plausible 2 m lab crane; every value that is an assumption says so.
# Frames (see docs/model.md): base frame F_b with x horizontal, y up, origin on the floor under the
# middle of the frame; platform frame F_p at the platform's reference point P on its top edge.
/**:
  ros__parameters:
    geometry:
      # A_1, A_2 (the two strands of the cable loop, 2 r_p apart so that they run parallel) and A_3,
      # pulleys on the ceiling beam at 3.0 m (assumed lab frame, l_b = 2.0 m between A_12 and A_3).
      exit_points: [-1.025, 3.0, -0.975, 3.0, 1.0, 3.0]
      # B_1, B_2: where the loop strands leave the drum D_p (either side of the drum, centred 0.2 m
      # left of P); B_3: top right corner. l_p = b_3x - b_12x = 0.4 m (assumed platform).
      anchor_points: [-0.225, 0.0, -0.175, 0.0, 0.2, 0.0]
      loop_drum_radius: 0.025        # r_p (m), assumed
      center_of_mass: [0.0, -0.15]   # c in F_p (m), assumed: below P, in the middle
      hoist_drum_radius: 0.03        # r_h (m), assumed
      gear_radii: [0.02, 0.04]       # r_g1, r_g2 (m), eq. 71, assumed
      gear_ratio: 10.0               # triple-stage reducer of the paper
      hoist_zero_length: 1.0         # h_l when the drum angle is zero (m): the homing reference
      # hoist_point: [0.03, -0.21]   # H in F_p (m), where it differs from eq. 71's construction
      #                              # c + [r_h, -(r_g1 + r_g2)], its default (measure it)
    platform:
      mass: 3.0                      # kg, assumed (platform, drum and hoist without payload)
    payload:
      max_mass: 10.0                 # kg, assumed rating
    cables:
      t_min: 5.0                     # N, keeps the cables taut (assumed)
      t_max: 220.0                   # N, as in the paper
      stiffness: [20000.0, 20000.0, 20000.0]  # k_i (N/m), eq. 17; 2 mm Dyneema over ~3 m (assumed)
    dynamics:
      # Only the simulated plant (cdpc_ros.sim) reads these; the kinetostatic model has no need.
      platform_inertia: 0.06         # kg m^2 about the platform's centre of mass (assumed)
      drum_inertia: 1.0e-5           # kg m^2 of the loop drum and hoist train at the loop drum
      structural_damping: 0.02       # cables' damping ratio at the platform's translation mode (assumed)
      swing_damping: 0.0             # damping ratio of the payload's swing (air drag neglected)
    winches:
      drum_radius: 0.05              # m: cable paid out per winch radian (assumed); one value for
                                     # the three winches, or [r_w1, r_w2, r_w3]
      max_velocity: 40.0             # rad/s at the winch (2 m/s of cable)
      max_acceleration: 400.0        # rad/s^2
      min_angle: -400.0              # rad: 20 m of cable either side of the homing reference
      max_angle: 400.0               # rad (the loop strands trade cable as the drum turns)
