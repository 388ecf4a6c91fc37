# cdpc_ros: the setting of the paper's Fig. 4 (t_max = 220 N, h_p = 0.5 m, l_b = 0.5 m).
# The paper gives neither l_p nor the platform's mass distribution: l_p = 0.1 m and the rest are
# assumptions, chosen so that eq. 45's closed forms apply (A_i at one height, B_i on the top edge).
/**:
  ros__parameters:
    geometry:
      exit_points: [-0.26, 2.0, -0.24, 2.0, 0.25, 2.0]   # l_b = 0.5 m, ceiling at 2.0 m (assumed)
      anchor_points: [-0.06, 0.0, -0.04, 0.0, 0.05, 0.0] # l_p = 0.1 m (assumed)
      loop_drum_radius: 0.01
      center_of_mass: [0.0, -0.25]    # half of h_p = 0.5 m below the top edge
      hoist_drum_radius: 0.01
      gear_radii: [0.01, 0.02]
      gear_ratio: 10.0
      hoist_zero_length: 0.0
    platform:
      mass: 2.0
    payload:
      max_mass: 20.0
    cables:
      t_min: 0.0
      t_max: 220.0
      stiffness: [20000.0, 20000.0, 20000.0]
    winches:
      drum_radius: 0.03
      max_velocity: 20.0
      max_acceleration: 200.0
      min_angle: -500.0
      max_angle: 500.0
