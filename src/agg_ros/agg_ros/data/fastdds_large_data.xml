<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS transport profile for the aggregate imaging graph.

  Images (1 MP rgb8 = 3 MB) and clouds (200k points = 2.4-4.8 MB) are far above Fast DDS's
  default shared-memory segment (about 512 KB) and socket buffers, which makes large
  samples fragment and, under best effort, get lost. This profile gives every participant
  a 64 MB shared-memory segment for processes on one host and UDPv4 with 4 MB socket
  buffers for other hosts (rig computer <-> analysis computer).

  `agg` commands and every node of this project set FASTRTPS_DEFAULT_PROFILES_FILE (and
  FASTDDS_DEFAULT_PROFILES_FILE) to this file unless the variable is already set, so a rig
  can point them at its own profile.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>agg_shm</transport_id>
        <type>SHM</type>
        <segment_size>67108864</segment_size>
        <port_queue_capacity>1024</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>agg_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <maxMessageSize>65500</maxMessageSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="agg_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>agg_shm</transport_id>
          <transport_id>agg_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <sendSocketBufferSize>4194304</sendSocketBufferSize>
        <listenSocketBufferSize>4194304</listenSocketBufferSize>
      </rtps>
    </participant>

    <!-- Reliable writers announce what they hold every 50 ms instead of every 3 s, so that
         acknowledgements (flow control and the player's final linger) arrive promptly. -->
    <data_writer profile_name="agg_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>

  </profiles>
</dds>
