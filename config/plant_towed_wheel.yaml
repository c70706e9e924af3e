# towed (castered) wheel with torsional elasticity and a relaxation-length tire
# source: classic towed-wheel shimmy problem (Pacejka 2006, ch. 5); closed-form Routh-Hurwitz boundary; values chosen for the check
# (shimmy_ros plant towed_wheel: docs/plants_and_charts.md)
model: towed_wheel
yaw_inertia_kg_m2: 1.0  # [kg m^2] chosen for the analytic check (light nose-wheel order of magnitude)
torsional_stiffness_nm_per_rad: 10000.0  # [N m/rad] chosen for the analytic check (light nose-wheel order of magnitude)
torsional_damping_nm_s_per_rad: 10.0  # [N m s/rad] chosen for the analytic check (light nose-wheel order of magnitude)
caster_length_m: 0.1  # [m] chosen for the analytic check (light nose-wheel order of magnitude)
contact_half_length_m: 0.05  # [m] chosen for the analytic check (light nose-wheel order of magnitude)
relaxation_length_m: 0.3  # [m] chosen for the analytic check (light nose-wheel order of magnitude)
cornering_stiffness_n_per_rad: 100000.0  # [N/rad] chosen for the analytic check (light nose-wheel order of magnitude)
aligning_stiffness_nm_per_rad: 0.0  # [N m/rad] chosen for the analytic check (light nose-wheel order of magnitude)
peak_side_force_n: 5000.0  # [N] chosen for the analytic check (light nose-wheel order of magnitude)
