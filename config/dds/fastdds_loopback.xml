<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile of the neck workspace: DDS traffic stays on this machine.

  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST only limits whom a participant looks for; Fast DDS
  still opens its UDP sockets on every interface (0.0.0.0 and the eth0 address), so a
  participant on another host that knows an address can discover the nodes and publish into
  the graph. This profile replaces the built-in transports by shared memory (same host, the
  fast path) and UDPv4 restricted to 127.0.0.1: every socket binds to loopback, every locator
  announced in discovery is a loopback one. env.sh, the runner and the test harness point
  FASTRTPS_DEFAULT_PROFILES_FILE (Fast DDS 2.x) and FASTDDS_DEFAULT_PROFILES_FILE (3.x) here.
  Checked by tests/test_dds_loopback.py (sockets, packets, and an outside participant).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>neck_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>neck_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="neck_loopback_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <!-- Announce every 1 s instead of 3 s: a process that joins (a `ros2` command,
                 a node) and missed the first exchange finds the graph within about 1 s. -->
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
        </builtin>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>neck_shm</transport_id>
          <transport_id>neck_udp_loopback</transport_id>
        </userTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
