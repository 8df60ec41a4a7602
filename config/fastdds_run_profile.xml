<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS profile of a run (system/dds.py, launch/bringup.launch.py): shared memory and
     UDP on 127.0.0.1 only, and a discovery that pairs a run's participants within ~0.5 s.
     A system over several hosts needs its own profile (README "Reliability and security"). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>scc_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>scc_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="smooth_constraint_control_run" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>scc_shm</transport_id>
        <transport_id>scc_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
