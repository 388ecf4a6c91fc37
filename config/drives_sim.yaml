# cdpc_ros: the motor bridge on the mock CAN backend: simulated CiA 402 drives on a python-can
# virtual channel inside the bridge's process. Load after drives.yaml:
#   ros2 run cdpc_ros motor_bridge_node --ros-args --params-file $(ros2 pkg prefix --share cdpc_ros)/config/crane.yaml --params-file $(ros2 pkg prefix --share cdpc_ros)/config/drives.yaml --params-file $(ros2 pkg prefix --share cdpc_ros)/config/drives_sim.yaml
/**:
  ros__parameters:
    can:
      interface: virtual
      channel: cdpc_sim
    simulate_drives: true
    # The simulated drives' heartbeats and their consumer of the bridge's come from Python threads
    # that share this process's GIL with the bridge; under load on a 2-core machine one was seen
    # 153 ms late. Real drives run them in firmware: keep drives.yaml's 150 ms on hardware.
    heartbeat_timeout: 0.5
    master:
      consumer_time: 0.5
