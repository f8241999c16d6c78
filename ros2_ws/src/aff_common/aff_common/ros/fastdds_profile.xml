<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS participant profile of every process of a run (aff_common.ros.domain sets
  FASTRTPS_DEFAULT_PROFILES_FILE to it unless the user set one). Only discovery is changed;
  the transports stay those of ROS_AUTOMATIC_DISCOVERY_RANGE (loopback: LOCALHOST).

  A participant announces itself 5 times 0.1 s apart by default, then every 3 s: a peer that
  was not listening yet in that half second (a node process still importing, a busy
  machine) found it only 3 s later. Here it announces for 1 s (20 times, 0.05 s apart),
  then every second.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="aff_sitl_run" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
