<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile every process of the project starts with (slidercrank_interface/ros_env.py sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already: a file of your own wins).
  Only the DataWriter defaults are changed; the QoS the nodes ask for (contract_qos.py) still win for
  everything rmw sets (history, depth, reliability, durability). The recorder starts with
  fastdds_recorder_profiles.xml instead: the same, plus UDP only for its participant.

  Why (issue 17, docs/recording-margin.md): a reliable writer keeps one entry per unacknowledged
  sample for each matched reader. With Fast DDS 2.14's defaults that list grows by one element per
  reallocation (allocated_samples 100, increment 1: the whole list is copied on every publish once
  a reader falls behind), and every sample sent restarts a nack-suppression timer of 0 s whose
  handler walks the whole list. A recorder that is stopped for a few seconds made both cost per
  publish in proportion to its backlog.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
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
    </data_writer>
  </profiles>
</dds>
