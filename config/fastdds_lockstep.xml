<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the smrac_ros node stack (loaded by run_all and the nodes unless
  FASTRTPS_DEFAULT_PROFILES_FILE is already set; see the manual, "Performance", "DDS profile").

  One change from Fast DDS's defaults, for reliable writers that publish a sample every lockstep
  step: the nack-suppression duration. After sending a sample, a reliable writer ignores NACKs
  of it from that reader for this long (the sample is assumed in flight). With the default of
  0 the per-reader suppression timer fires after every sample: one wakeup of the participant's
  event thread per sample and reader, which takes the writer's mutex against the thread that is
  publishing the next sample. Measured here (2 cores, processes): about 15 event-thread wakeups
  per step in the plant node and 1200-1340 steps/s; with 20 ms, under 1 per step and 1530-1770
  steps/s (and the bare floor of bench/lockstep_floor.py 2050-2230 -> 2230-2540). The trade-off:
  a NACK that arrives within 20 ms of the sample it asks for is ignored, so a sample lost in
  transit (rare on shared memory) is resent only after the reader's next NACK, i.e. after the
  next heartbeat (periodic, 3 s). History, reliability and durability still come from the ROS QoS.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="smrac_lockstep_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>20000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
