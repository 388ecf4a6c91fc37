<?xml version="1.0" encoding="UTF-8" ?>
<!-- cdpc_ros: the Fast DDS profile of the crane's processes (FASTRTPS_DEFAULT_PROFILES_FILE).
     UDPv4 on every interface, no shared-memory transport: with shared memory, a reader that
     joins (a `ros2 topic echo` on the crane PC) makes the writer's process run Fast DDS's
     shared-memory port health check, which holds the writer's mutex for about 333 ms inside
     rcl_publish, and rclpy does not release the GIL there: every thread of that process
     waits. The launch file sets it for the processes it starts (launch argument dds_profile);
     docs/hardware.md says why, and what ROS_AUTOMATIC_DISCOVERY_RANGE must be with it.
     Participants announce themselves every second (leaseAnnouncement; Fast DDS's default is
     3 s): a process started late, on this host or another (docs/deployment.md), discovers
     the crane's within that period even when its first announcements go unanswered. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cdpc_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="cdpc_udp_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>cdpc_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
