# cdpc_ros: run the motor bridge on the mock CAN backend: simulated CiA 402 drives on a python-can
# virtual channel inside the bridge's process. Load after drives.yaml:
#   --params-file config/crane.yaml --params-file config/drives.yaml \
#   --params-file config/drives_sim.yaml
motor_bridge:
  ros__parameters:
    can:
      interface: virtual
      channel: cdpc_sim
    simulate_drives: true
    # The simulated drives' heartbeats come from Python threads that share this process's GIL with
    # the bridge; under load on a 2-core machine one was seen 153 ms late. Real drives produce them
    # in firmware: keep drives.yaml's 150 ms consumer time on hardware.
    heartbeat_timeout: 0.5
