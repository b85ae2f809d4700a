<?xml version="1.0" encoding="UTF-8"?>
<!--
  The Fast DDS profile reachable_space_node runs with (ros/fastdds.py, docs/NODE.md "Transport").
  Fast DDS's default transports (shared memory + UDPv4) with one change: a shared-memory segment
  of 4 MiB instead of 512 KiB. The segment is the publishing participant's: every sample the node
  sends to a subscriber on the same host is copied into it, fragment by fragment, and a fragment
  that does not fit makes Fast DDS reclaim the oldest fragments not yet read, which a reliable
  reader then recovers by the NACK/resend exchange (~10 ms). An end-effector polytope cut by
  thousands of planes is up to ~600 KB, its markers up to ~2 MB per tick.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>reachable_space_shm</transport_id>
        <type>SHM</type>
        <segment_size>4194304</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>reachable_space_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="reachable_space_node" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>reachable_space_shm</transport_id>
          <transport_id>reachable_space_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
