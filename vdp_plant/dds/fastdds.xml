<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS settings of the loop, for every node of a run (vdp run sets
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already).
     A reliable writer's heartbeat every 100 ms instead of Fast DDS's 3 s: a reader that
     matches late (a latched run info, the handshake of step 0) and an acknowledgement
     the plant waits for at the end of a run arrive within 0.1 s, not up to 3 s.
     Measured: a 2-step run with separate processes, 4.1 s before, 1.4 s with it.
     A participant's first announcements: 20 over its first 2 s, not Fast DDS's 5 over
     0.4 s.  A node started after another's first announcements learns of it only at
     that one's next, 3 s later: a probe of `vdp check-controller` and the node it
     started found each other 3 s late in about 1 session of 4 before, in none of 30
     with it.
     A participant's announcements after those: every 0.5 s, not Fast DDS's 3 s.  A node
     that joins a running loop (vdp switch, ros2 topic echo, a monitor of the user's)
     learns of the loop's nodes only at their next announcement: `vdp switch` found the
     plant's parameter services 0.01-2.76 s after its start before, 0.01-0.62 s with it. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="vdp_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <publisher profile_name="vdp_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </publisher>
</profiles>
