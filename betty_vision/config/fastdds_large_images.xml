<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for Betty's images: a 16 MiB shared-memory segment, so that best-effort
     (SensorData QoS) images larger than the default 512 KiB segment (a 640x480 bgr8 frame is
     900 KiB) are not dropped between processes on one host. Used via
     FASTRTPS_DEFAULT_PROFILES_FILE; see betty_vision/middleware.py. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="betty_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
