<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS for a graph across machines (docs/guides/operating.md, "Several machines"): point
     FASTRTPS_DEFAULT_PROFILES_FILE at this file on each machine.

     The graph's topics are reliable and kept in order (eyerobot_common/graph.py): a reader
     hands on no message after a lost one until the writer has sent it again, and the writer
     sends it again when the reader's NACK answers its next heartbeat. Fast DDS's writers send
     a heartbeat every 3 s (and one with the data now and then): over a link losing 1 % of its
     packets, the simulator's state at 500 Hz then reached the controller 290 ms late (p50)
     and up to 3 s late, so that the controller held on stale state again and again, and
     reached no sample in 120 s (tests/test_cross_machine.py, two network namespaces). Every
     10 ms, a lost message costs at most about 10 ms plus the link's round trip. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="eyerobot_network" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
