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

  NACK suppression 10 ms (Fast DDS: 0). A reliable writer starts a timer per reader
  with every sample it sends, which after the suppression time lets the reader's NACKs
  for it be answered again. At 0 the timer fires at once and is idle by the next
  sample, so every sample woke the writer's event thread: 10.5 futex calls per bare
  ping-pong round trip in the echo, 6.3 with 10 ms (strace -c), and the ping-pong
  8000-9300 round trips/s instead of 6900-7600. Repairs still come with the 100 ms
  heartbeats: a NACK is only ignored within 10 ms of the sample's send.

  Participants announce themselves every 0.5 s, not Fast DDS's 3 s. The launcher's
  listener comes up before the nodes, and in half or more of all runs one of its readers
  (/gait_events) matched the simulator only at its next periodic announcement, so the
  first state waited ~1 s (benchmarks/bench_startup.py: 0.65-1.50 s against 0.05 s). It
  costs each participant two small loopback packets a second; the lease (20 s) is
  unchanged.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="uvg_ros_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="uvg_ros_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
        <nack_supression_duration>
          <sec>0</sec>
          <nanosec>10000000</nanosec>
        </nack_supression_duration>
      </times>
    </data_writer>
  </profiles>
</dds>
