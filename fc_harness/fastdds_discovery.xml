<?xml version="1.0" encoding="UTF-8" ?>
<!-- The FastDDS participant profile fc-run gives its processes (fc_harness.graph.isolated_env),
     unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE is set already. FastDDS announces a new participant
     5 times, 0.1 s apart, then every 3 s: a node that starts later than that (a Python process
     takes 1-2 s here) is found only at the next 3-s announcement. 40 announcements cover 4 s. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fc_run_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>40</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
