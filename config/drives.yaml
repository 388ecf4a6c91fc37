# cdpc_ros: the winch drives of the motor bridge (ros2 run cdpc_ros motor_bridge_node --ros-args
# --params-file config/crane.yaml --params-file config/drives.yaml). Hardware defaults: SocketCAN
# on can0 at 1 Mbit/s. For the simulation: -p can.interface:=virtual -p simulate_drives:=true.
motor_bridge:
  ros__parameters:
    can:
      interface: socketcan
      channel: can0
      bitrate: 1000000
    simulate_drives: false
    control_rate: 200.0          # Hz: SYNC period 5 ms
    heartbeat_period: 0.05       # s: written to 0x1017 of every drive
    heartbeat_timeout: 0.15      # s: consumer time, three producer periods
    boot_timeout: 2.0            # s
    command_timeout: 0.1         # s: watchdog, then hold position
    jump_tolerance: 1.5          # x winches.max_velocity between two commands (their stamps)
    max_lag: 0.25                # s at winches.max_velocity the drive targets may trail
    realtime_priority: 50        # SCHED_FIFO of the SYNC thread (needs rtprio; 0: normal)
    drives:
      node_ids: [1, 2, 3]                  # winch 1 (loop strand 1), winch 2 (strand 2), winch 3
      counts_per_revolution: [4096, 4096, 4096]
      gear_ratio: [10.0, 10.0, 10.0]       # motor revolutions per winch revolution
      sign: [1, 1, 1]                      # -1 where a positive count pulls cable in
      offset: [0, 0, 0]                    # counts at zero winch angle (homing reference)
      rated_torque: [1.27, 1.27, 1.27]     # N m at the motor (0x6076)
