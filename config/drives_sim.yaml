# cdpc_ros: the motor bridge driving the simulated crane (drives and MuJoCo plant in a process of
# their own) over a udp_multicast CAN bus, as it drives hardware; drives.yaml's values otherwise.
# Use it instead of drives.yaml (one drives file: -p after it overrides it):
#   ros2 run cdpc_ros simulated_crane --ros
#   ros2 run cdpc_ros motor_bridge_node --ros-args --params-file $(ros2 pkg prefix --share cdpc_ros)/config/crane.yaml --params-file $(ros2 pkg prefix --share cdpc_ros)/config/drives_sim.yaml
/**:
  ros__parameters:
    can:
      interface: udp_multicast
      channel: 239.74.163.2:43113  # group:port; simulated_crane --channel must match
      bitrate: 1000000
    simulate_drives: false
    # Hz: SYNC period 10 ms (0x60C2 = 1 x 10^-2 s). The simulated drives and their plant
    # (advanced every 2 ms) run in Python beside the nodes: at 200 Hz a 2-core machine leaves the drives 0.2-0.3 s
    # behind the commands and the motions abort on tracking. The kinematics node runs at this
    # rate too where it drives the simulation (the launch's simulate:=true, the demo, the
    # benches); hardware: drives.yaml's 200 Hz.
    control_rate: 100.0
    heartbeat_period: 0.05       # s: the drives' heartbeat, written to their 0x1017
    # The simulated drives' heartbeats and their consumer of the bridge's run in Python threads
    # of the plant's process on a shared machine: seen 153 ms late under load, and all three
    # 650-683 ms late at once while a storm of ros2 commands started beside the crane on 2
    # cores. Real drives run them in firmware: keep drives.yaml's 150 ms on hardware.
    heartbeat_timeout: 1.0       # s: the bridge's consumer time of the drives' heartbeats
    # SYNCs a drive leaves unanswered while the others answer them, and as many periods of
    # slack in how far a drive may move between two TPDOs (it may sample that much late). The
    # simulated drives answer from a Python process beside the nodes, one after the other, and
    # leave unanswered a SYNC they handle more than a period late: on a loaded 2-core machine
    # one was seen 4 SYNCs behind the others, and one sampled its position 43 ms after a SYNC
    # 11 ms from the one before. 100 cycles is the heartbeat timeout's 1 s; a drive in firmware
    # answers every SYNC within its period: drives.yaml's 3.
    tpdo_timeout_cycles: 100
    boot_timeout: 2.0            # s
    master:
      node_id: 127               # the bridge's heartbeat: COB-ID 0x77F
      heartbeat_period: 0.05     # s
      consumer_time: 1.0         # s, written to every drive's 0x1016:01 (the same stalls)
      abort_option: 3            # the drives' 0x6007 when the bridge is lost: quick stop
    command_timeout: 0.1         # s: watchdog of a command stream, then the drives stop and hold
    jump_tolerance: 1.5          # x winches.max_velocity x (time since the last command + a cycle)
    max_lag: 0.25                # s at winches.max_velocity the drive targets may trail
    command_extrapolation: 0.05  # s a late command is carried on at its velocity, then a stop
    command_delay: 0.0           # s: the jitter buffer of a command stream
    planner_timeout: 1.0         # s without cdpc/planner_alive, then a trajectory stops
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
