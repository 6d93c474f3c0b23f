"""
A DDS participant from outside the machine's loopback, for tests/test_dds_loopback.py.

Run as `python dds_outsider.py ADDRESS DURATION_S`: the participant's only transport is UDPv4
restricted to ADDRESS (a non-loopback address of this host, as a participant on another
machine would see it), with that address as its initial peer. For DURATION_S it publishes
loads on the graph's load topic and a topic of its own, then prints one JSON line: the nodes
and topics it discovered. ROS_DOMAIN_ID comes from the environment.
"""

import json
import os
import pathlib
import sys
import tempfile
import time

PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>outside_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>{address}</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="outsider" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>outside_udp</transport_id></userTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""
OUTSIDER_TOPIC = '/outsider_probe'


def main():
    """Join the domain through ADDRESS, publish, and report what was discovered."""
    address, duration = sys.argv[1], float(sys.argv[2])
    profile = pathlib.Path(tempfile.mkdtemp()) / 'outsider.xml'
    profile.write_text(PROFILE.format(address=address))
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    os.environ['FASTDDS_DEFAULT_PROFILES_FILE'] = str(profile)
    # SUBNET: rmw_fastrtps adds no transport of its own; the static peer is the host address.
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    os.environ['ROS_STATIC_PEERS'] = address
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('outsider')
    loads = node.create_publisher(WrenchStamped, '/neck/desired_head_load', 10)
    own = node.create_publisher(String, OUTSIDER_TOPIC, 10)
    nodes, topics = set(), set()
    deadline = time.monotonic() + duration
    while time.monotonic() < deadline:
        load = WrenchStamped()
        load.header.frame_id = 'head_cog'
        load.wrench.force.x = 10.0
        loads.publish(load)
        own.publish(String(data='from outside'))
        rclpy.spin_once(node, timeout_sec=0.1)
        nodes.update(n for n in node.get_node_names() if n != 'outsider')
        topics.update(name for name, _ in node.get_topic_names_and_types())
    print(json.dumps({'nodes': sorted(nodes), 'topics': sorted(topics)}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
