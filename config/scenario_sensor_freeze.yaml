# Closed loop at 25 m/s (shimmy_simulate --speed 25 --damper-gain 10): the damper's gyro
# freezes for 2 s at t = 0.3 s (while the start disturbance still rings), then
# comes back. See docs/faults.md.
seed: 1
description: gyro freeze during closed loop
events:
  - name: gyro freeze
    kind: sensor_freeze
    sensor: gyro
    trigger: {time_s: 0.3}
    duration_s: 2.0
