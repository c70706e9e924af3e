# Closed loop at 25 m/s (shimmy_simulate --speed 25 --damper-gain 10): the gear is knocked
# (a 1-cosine bump at t = 1 s), and while the damper answers it the actuator sticks for
# 1.5 s once |psi| exceeds 2 mrad. See docs/faults.md.
seed: 2
description: actuator stuck after a bump, during closed loop
events:
  - name: bump
    kind: runway_bump
    trigger: {time_s: 1.0}
    height_m: 0.03
    length_m: 0.5
  - name: actuator stuck
    kind: actuator_stuck
    trigger: {state: psi, abs_above: 0.002}
    duration_s: 1.5
