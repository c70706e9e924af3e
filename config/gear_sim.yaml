# gear_sim node parameters (ros2 run shimmy_ros gear_sim --ros-args --params-file THIS).
# Doubles are written with a decimal point: ROS rejects 1 where a double is declared.
# Gear parameters can be overridden here too, as gear.<name> (see the README).
/**:
  ros__parameters:
    gear_file: ''                  # '' = config/light_aircraft_nose_gear.yaml
    publish_rate_hz: 200.0
    model_step_s: 0.001
    as_fast_as_possible: false
    velocity_source: constant      # or ramp
    velocity.constant_m_s: 15.0
    velocity_timeout_s: 0.5
    initial_disturbance_rad: 0.001
    runway.kind: flat              # flat | bump | iso8608 | csv
    record: true
    record_dir: shimmy_runs
