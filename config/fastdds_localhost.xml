<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS profile of sdbm_ros's processes when discovery stays on this machine
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, no ROS_STATIC_PEERS; sdbm_ros/nodes/middleware.py):
  fastdds.xml (no type propagation, why is there) and one more setting, the participant's user
  data on UDP over loopback (defaultUnicastLocatorList 127.0.0.1) instead of shared memory.

  Why (issue #21, measured 2026-12-21): in Fast DDS's shared-memory transport a writer locks
  the reader's port mutex (a process-shared pthread mutex, not robust) for every sample. A
  process that is SIGKILLed or stopped while it holds its own port's mutex blocks every writer
  towards it: the lock waits BOOST_INTERPROCESS_TIMEOUT_WHEN_LOCKING_DURATION_MS, 1000 ms in
  Fast DDS's thirdparty/boost/include/boostconfig.hpp, and throws, and the next sample waits
  again. In the process graph the brake, after the controller's SIGKILL, published nothing
  for 1.0-2.0 s (native stack: Port::try_push -> interprocess_mutex::lock, under the node's
  publish), so its fail-safe came that much later. Over UDP a dead reader costs a writer
  nothing: in 240 SIGSTOPs of the controller at random moments the brake stalled 9 times on
  shared memory and 0 times on UDP. Discovery already runs on UDP (rmw_fastrtps_cpp's
  metatraffic locator): with this profile the processes open no shared-memory port at all.
  With static peers on other hosts the data must reach their addresses: fastdds.xml then.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="sdbm_ros_participant" is_default_profile="true">
      <rtps>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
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
