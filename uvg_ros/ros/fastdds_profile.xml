<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for uvg_ros runs (rosenv.ros_environment points
  FASTDDS_DEFAULT_PROFILES_FILE here unless the caller set one).

  Reliable writers announce what they hold with heartbeats, and readers acknowledge
  (or ask for repairs) only in answer to one. Fast DDS sends them every 3 s by default,
  so a node that waits at its end for its last samples to be acknowledged waited up to
  3 s, and a reader that missed a sample under load waited as long for the repair.
  100 ms costs a few small loopback packets per writer per period.
  ROS QoS (history, depth, reliability, durability) still comes from the nodes.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="uvg_ros_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
