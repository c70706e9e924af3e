# Global sensitivity of the critical velocity of the shipped nose gear to its tolerances:
# Sobol' first-order and total indices (docs/sensitivity.md).
# Run: shimmy_study config/study_sobol.yaml -o sobol/   (a few seconds)
name: sobol
sensitivity:
  method: sobol            # or morris (screening: trajectories instead of base points)
  samples: 256             # base points N: N x (parameters + 2) = 1536 critical velocities
  seed: 2024
  parameters:              # as monte_carlo: any numeric gear parameter, truncated distributions
    torsional_damping_nm_s_per_rad: {distribution: lognormal, tolerance_rel: 0.2}
    aircraft_mass_kg: {distribution: uniform, tolerance: 150.0}
    yaw_inertia_kg_m2: {distribution: normal, tolerance_rel: 0.1}
    torsional_stiffness_nm_per_rad: {distribution: normal, tolerance_rel: 0.05}
quantities:
  - critical_velocity
