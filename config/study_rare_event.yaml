# How likely is shimmy below 5.3 m/s (19 km/h) with the tolerances of study_tolerances.yaml?
# About 1e-3: importance sampling about the most probable failure point (docs/sensitivity.md),
# beside plain Monte Carlo of the monte_carlo section's samples.
# Run: shimmy_study config/study_rare_event.yaml -o rare/   (a few seconds)
name: rare_event
monte_carlo:
  samples: 2000
  seed: 2024
  parameters:
    torsional_damping_nm_s_per_rad: {distribution: lognormal, tolerance_rel: 0.2}
    aircraft_mass_kg: {distribution: uniform, tolerance: 150.0}
    yaw_inertia_kg_m2: {distribution: normal, tolerance_rel: 0.1}
    wheel_polar_inertia_kg_m2: {distribution: normal, tolerance_rel: 0.1}
    torsional_stiffness_nm_per_rad: {distribution: normal, tolerance_rel: 0.05}
    bending_stiffness_nm_per_rad: {distribution: normal, tolerance_rel: 0.05}
quantities:
  - critical_velocity
reference_speed_m_s: 5.3
rare_event:
  samples: 2000            # importance samples (speed_m_s: default reference_speed_m_s)
elasticities: false
