<?xml version="1.0" encoding="UTF-8" ?>
<!-- The test runs' Fast DDS participants (conftest.py points FASTRTPS_DEFAULT_PROFILES_FILE
     here unless it is set): each announces itself every 0.5 s instead of Fast DDS's 3 s.
     A process that joins a running graph (eyerobot-ctl, eyerobot-jog, a test's node, a
     player) is found by the graph's participants only at their next announcement: with
     3 s, each such process waited 0 to 3 s (1.5 s on average) before it saw a service or
     a topic of the graph; with 0.5 s, at most half a second. Nothing else changes: the
     lease duration stays Fast DDS's 20 s, discovery stays on this machine (conftest.py's
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), and the transports are rmw_fastrtps's. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="eyerobot_tests" is_default_profile="true">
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
</profiles>
