<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile the shimmy_ros nodes start with (gear_sim, shimmy_damper), unless
  FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE names another, or
  RMW_IMPLEMENTATION is not Fast DDS (shimmy_ros/ros/middleware.py).

  One setting, for the writers: a reliable writer arms a NACK-suppression timer for its
  readers with every sample it sends. With Fast DDS's default duration of zero, each sample
  wakes the middleware's event thread at once, and that thread then waits for the writer
  lock the publishing thread still holds: at 1 kHz on two topics about 3400 wake-ups a
  second. With 5 ms the timer is armed once per 5 ms (about 800 a second). The only effect
  on delivery: a NACK for a sample sent less than 5 ms earlier is not answered by a resend
  (the sample is still on its way); the next NACK is.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="shimmy_ros_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>5000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
