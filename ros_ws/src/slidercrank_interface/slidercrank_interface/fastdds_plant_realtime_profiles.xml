<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of a realtime plant's process (slidercrank_interface/ros_env.py,
  use_plant_profiles: the plant's main picks it before rclpy.init when its clock_mode is realtime
  and FASTRTPS_DEFAULT_PROFILES_FILE is the project's own file; it also sets
  RMW_FASTRTPS_PUBLICATION_MODE=AUTO, without which rmw_fastrtps makes every writer synchronous
  whatever the file says). Every other process, and a lockstep plant, starts with
  fastdds_profiles.xml: the writer defaults below are that file's, plus the items marked "plant".

  Why (issue 17, docs/recording-margin.md "When the recorder comes back"): a synchronous reliable
  writer's repairs go out from the participant's one unlimited sender thread, which holds the
  writer's mutex for every repaired sample. A recorder that came back after a 9 s stall had
  ~27 000 samples repaired at once and the plant's publish() waited 50 to 200 ms once. Here
  publish() only queues the sample; a flow controller's thread sends it, new samples before
  repairs, within a bandwidth limit. Not in lockstep: there each sample waits for its command
  and the asynchronous hand-over halved the lockstep throughput.

  With AUTO, rmw_fastrtps also leaves the history memory policy and data sharing to the profile:
  both are set below to what rmw sets otherwise (PREALLOCATED_WITH_REALLOC, data sharing off), for
  the writers and the readers, so that only the publication mode differs.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="slidercrank_plant_participant" is_default_profile="true">
      <rtps>
        <!-- plant: max_bytes_per_period per period_ms, 20 000 B / 5 ms = 4 MB/s (the plant's three
             1 kHz topics to three readers are ~1.5 MB/s). A message above max_bytes_per_period is
             sent in fragments of that size, one per period. -->
        <flow_controller_descriptor_list>
          <flow_controller_descriptor>
            <name>slidercrank_flow</name>
            <scheduler>FIFO</scheduler>
            <max_bytes_per_period>20000</max_bytes_per_period>
            <period_ms>5</period_ms>
          </flow_controller_descriptor>
        </flow_controller_descriptor_list>
      </rtps>
    </participant>
    <data_writer profile_name="slidercrank_writer" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <!-- Reserve the history (capped at each writer's depth) and, with it, the per-reader
               lists up front: no reallocation on publish. interface.MARGIN_SAMPLES. -->
          <allocated_samples>10000</allocated_samples>
        </resourceLimitsQos>
      </topic>
      <times>
        <!-- A reader that missed samples (a recorder that was stopped, its socket full) asks for
             them when it gets a heartbeat, 256 per request: at Fast DDS's 3 s a backlog of a few
             thousand took longer to repair than the plant waits at shutdown (issue 17). -->
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
        <!-- At most one pass over a reader's unacknowledged samples per 20 ms instead of one per
             sample sent; a NACK for a sample sent less than 20 ms ago waits for the next one. -->
        <nackSupressionDuration>
          <sec>0</sec>
          <nanosec>20000000</nanosec>
        </nackSupressionDuration>
      </times>
      <qos>
        <!-- plant: kept by rmw_fastrtps only with RMW_FASTRTPS_PUBLICATION_MODE=AUTO. -->
        <publishMode>
          <kind>ASYNCHRONOUS</kind>
          <flow_controller_name>slidercrank_flow</flow_controller_name>
        </publishMode>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="slidercrank_plant_reader" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
