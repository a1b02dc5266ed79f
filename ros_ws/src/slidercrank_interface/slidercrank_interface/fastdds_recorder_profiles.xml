<?xml version="1.0" encoding="UTF-8"?>
<!--
  The recorder's Fast DDS profile (slidercrank-record with localhost discovery, the project's
  default; ros_env.use_recorder_profiles). Its participant talks UDPv4 on the loopback only, no
  shared memory: a writer pushes into a stopped reader's shared-memory port until it is full,
  then Fast DDS 2.14 declares the port dead and re-creates it, so a recorder that was stopped
  (SIGSTOP, swapped out, starved) kept listening on the orphaned port after it went on and
  received nothing more (issue 17), and every publish re-opened the port meanwhile. Over UDP the
  kernel drops what the stopped reader's socket cannot hold and the reliable writers repair it
  from their history. slidercrank-live starts with this file too: it only reads, and a late
  joiner finds a running graph's participants sooner over UDP than over shared memory (docs/live.md);
  so does slidercrank-controller: one restarted after a stopped one heard samples (docs/realtime.md).
  The DataWriter defaults below are those of fastdds_profiles.xml:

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
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>slidercrank_recorder_udp</transport_id>
        <type>UDPv4</type>
        <!-- The kernel's default socket buffer (rmem_default, 208 KiB) holds ~100 small datagrams,
             30 ms of the graph's traffic: a recorder descheduled longer lost datagrams and got
             them only from the next heartbeat's repair (command latency at the recorder p50
             245 ms, p99 3.6 s in scripts/bench_realtime.py). Linux caps it at rmem_max. -->
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="slidercrank_recorder" is_default_profile="true">
      <rtps>
        <!-- Discovery as rmw sets it up for ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (unicast on
             the loopback, no multicast, 127.0.0.1 as the initial peer), written here because
             use_recorder_profiles starts this process with SYSTEM_DEFAULT: with LOCALHOST,
             rmw_fastrtps (Jazzy) gives the participant shared memory whatever this file says. -->
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
        <userTransports>
          <transport_id>slidercrank_recorder_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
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
    </data_writer>
  </profiles>
</dds>
