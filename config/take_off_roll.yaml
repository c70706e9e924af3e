# A take-off roll through the critical velocity on an ISO 8608 class C runway, at 1 kHz.
/**:
  ros__parameters:
    publish_rate_hz: 1000.0
    velocity_source: ramp
    velocity.ramp_start_m_s: 0.0
    velocity.ramp_rate_m_s2: 1.5
    velocity.ramp_end_m_s: 30.0
    runway.kind: iso8608
    runway.iso_class: C
    runway.seed: 7
