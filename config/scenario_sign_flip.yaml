# Closed loop at 25 m/s (shimmy_simulate --speed 25 --damper-gain 10): from t = 2 s the
# actuator's moment is reversed (a wiring error): the damper pumps energy into the shimmy.
# See docs/faults.md.
seed: 3
description: actuator sign flip during closed loop
events:
  - name: sign flip
    kind: actuator_sign_flip
    trigger: {time_s: 2.0}
    duration_s: 2.0
