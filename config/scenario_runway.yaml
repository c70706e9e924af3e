# Open loop on a take-off roll (shimmy_simulate --ramp 5:1:30 --duration 20): a bump once
# the speed passes 8 m/s, and 100 m of ISO 8608 class E roughness from t = 10 s.
# See docs/faults.md.
seed: 4
description: a runway bump and a rough patch on a take-off roll
events:
  - name: bump at 8 m/s
    kind: runway_bump
    trigger: {speed_above_m_s: 8.0}
    height_m: 0.03
    length_m: 1.0
    offset_m: 2.0
  - name: rough patch
    kind: runway_patch
    trigger: {time_s: 10.0}
    iso_class: E
    length_m: 100.0
    seed: 11
