<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS profile sdbm_ros's processes start with when FASTDDS_DEFAULT_PROFILES_FILE is not
  set (sdbm_ros/nodes/middleware.py): the default participant, with one change, no type
  propagation. Every process of the graph registers the types it uses, so matching by type
  name is all it needs; with type propagation on, each participant asks the others (the
  TypeLookup service) for every endpoint type it has not registered itself, which at a
  start-up of 11 participants is hundreds of requests, and Fast DDS 3.2's reply thread
  (dds.tls.replies) was seen to crash there once (a general protection fault, CI, 2026-12-21).
  Discovery, transports and QoS stay what rmw_fastrtps_cpp makes of them.
  With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (and no ROS_STATIC_PEERS) the processes start
  with fastdds_localhost.xml instead: this profile and user data over UDP on loopback.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="sdbm_ros_participant" is_default_profile="true">
      <rtps>
        <propertiesPolicy>
          <properties>
            <property>
              <name>fastdds.type_propagation</name>
              <value>disabled</value>
            </property>
          </properties>
        </propertiesPolicy>
      </rtps>
    </participant>
    <!--
      /diagnostics: a heartbeat every 50 ms (Fast DDS: 3 s). A node's final report at shutdown
      waits until every reader has acknowledged it (nodes/base.final_acked, at most 1 s), and a
      reader acknowledges on the writer's periodic heartbeat only: every shutdown waited the
      whole second (measured 2026-12-21: acknowledged after 0.4-0.7 s or not within 2 s with the
      default, after 106 ms with 100 ms). The topic carries one report a second per node.
    -->
    <data_writer profile_name="/diagnostics">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
