# cdpc_ros: the winch drives of the motor bridge. Hardware defaults: SocketCAN on can0 at 1 Mbit/s.
#   ros2 run cdpc_ros motor_bridge_node --ros-args --params-file $(ros2 pkg prefix --share cdpc_ros)/config/crane.yaml --params-file $(ros2 pkg prefix --share cdpc_ros)/config/drives.yaml
# The simulated drives in the bridge's own process instead, -p after the file wins:
#   ros2 run cdpc_ros motor_bridge_node --ros-args --params-file $(ros2 pkg prefix --share cdpc_ros)/config/crane.yaml --params-file $(ros2 pkg prefix --share cdpc_ros)/config/drives.yaml -p can.interface:=virtual -p simulate_drives:=true
# Only the motor bridge reads this file; its parameters are under /** so that -p overrides them.
# Pass one drives file: where two files set a parameter, the last file wins even over -p (rcl).
/**:
  ros__parameters:
    can:
      interface: socketcan
      channel: can0
      bitrate: 1000000
    simulate_drives: false
    control_rate: 200.0          # Hz: SYNC period 5 ms (0x60C2 = 5 x 10^-3 s)
    heartbeat_period: 0.05       # s: the drives' heartbeat, written to their 0x1017
    heartbeat_timeout: 0.15      # s: the bridge's consumer time of the drives' heartbeats
    tpdo_timeout_cycles: 3       # SYNCs in a row without a drive's position TPDO, then a stop
    boot_timeout: 2.0            # s
    master:
      node_id: 127               # the bridge's heartbeat: COB-ID 0x77F
      heartbeat_period: 0.05     # s
      consumer_time: 0.15        # s, written to every drive's 0x1016:01 (3 heartbeat periods)
      abort_option: 3            # the drives' 0x6007 when the bridge is lost: quick stop
    command_timeout: 0.1         # s: watchdog of a command stream, then the drives stop and hold
    jump_tolerance: 1.5          # x winches.max_velocity x (time since the last command + a cycle)
    max_lag: 0.25                # s at winches.max_velocity the drive targets may trail
    command_extrapolation: 0.05  # s a late command is carried on at its velocity, then a stop
    command_delay: 0.0           # s: jitter buffer of a command stream; 0 follows at once
    planner_timeout: 1.0         # s without cdpc/planner_alive, then a trajectory stops
    trajectory:
      start_tolerance: 0.001     # rad: a trajectory's first point from the drives' targets
    chatter:
      max_reversals: 4           # per winch within the window; more halts
      window: 1.0                # s
      min_amplitude: 0.01        # rad: smaller swings are not counted
    realtime_priority: 55        # SCHED_FIFO of the CAN process's SYNC thread (0: normal)
    drives:
      eds: ['']                            # the drives' EDS file(s); [''] the built-in dictionary
      allow_unsupervised: false            # true accepts drives without 0x1016 / 0x6007
      node_ids: [1, 2, 3]                  # winch 1 (loop strand 1), winch 2 (strand 2), winch 3
      counts_per_revolution: [4096, 4096, 4096]
      gear_ratio: [10.0, 10.0, 10.0]       # motor revolutions per winch revolution
      sign: [1, 1, 1]                      # -1 where a positive count pulls cable in
      offset: [0, 0, 0]                    # counts at zero winch angle (homing reference)
      rated_torque: [1.27, 1.27, 1.27]     # N m at the motor (0x6076)
