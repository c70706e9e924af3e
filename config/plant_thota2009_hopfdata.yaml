# torsion, lateral and longitudinal bending nose gear: the variant that produced the Toolbox file hopfdata.m
# source: Thota, Krauskopf, Lowenberg (Dynamical Systems Toolbox V2, nlgshimmy): 7d.f equations, Matlab parameterset.m / odefile1.m values, AUTO/hopfdata.m
# (shimmy_ros plant thota2009_hopfdata: docs/plants_and_charts.md; reproduces the Hopf
# curves of the Toolbox file AUTO/hopfdata.m, pinned in test/test_thota_published.py)
model: thota2009_hopfdata
caster_length_m: 0.12  # [m] Matlab/parameterset.m parameters(2) = e
torsional_damping_nm_s_per_rad: 45.0  # [N m s/rad] Matlab/parameterset.m parameters(8) = k = -45 (sign: the file adds k psi_dot)
vertical_force_n: 20000.0  # [N] AUTO/hopfdata.m first point (20 kN)
contact_half_length_m: 0.1  # [m] Matlab/parameterset.m parameters(1) = a
torsional_stiffness_nm_per_rad: 100000.0  # [N m/rad] Matlab/parameterset.m parameters(5) = c = -100000 (sign: the file adds c psi)
tread_damping_nm2_per_rad: 270.0  # [N m^2/rad] Matlab/parameterset.m parameters(9) = kappa = -270 (sign: the file adds kappa psi_dot / V)
rake_angle_rad: 0.1571  # [rad] Matlab/odefile1.m rake = 0.1571
bending_stiffness_nm_per_rad: 33534300.0  # [N m/rad] Matlab/parameterset.m parameters(14) = ksdelta = -3.35343E+07
bending_damping_nm_s_per_rad: 40.0  # [N m s/rad] deduced from AUTO/hopfdata.m (least squares over its Hopf points: 39.99999; parameterset.m: 150)
yaw_inertia_kg_m2: 1.0  # [kg m^2] Matlab/parameterset.m parameters(3) = Iz = 1
bending_inertia_kg_m2: 1.0  # [kg m^2] Matlab/odefile1.m (no inertia divides the lateral equation)
aligning_coefficient_m_per_rad: 2.0  # [m/rad] Matlab/parameterset.m parameters(7) = cMa = -2 (sign: the file adds F_z cMa ...)
relaxation_length_m: 0.3  # [m] Matlab/parameterset.m parameters(10) = sigma
aligning_limit_rad: 0.17453292519943295  # [rad] Matlab/parameterset.m parameters(11) = alphag = 10 deg
wheel_radius_m: 0.362  # [m] Matlab/odefile1.m in eeff
gear_length_m: 2.5  # [m] Matlab/odefile1.m hlg = 2.5
side_force_factor_per_rad: 3.0  # [1/rad] Matlab/odefile1.m Fy = 3*atan(7 tan alpha)...
longitudinal_stiffness_nm_per_rad: 40000000.0  # [N m/rad] deduced from AUTO/hopfdata.m (equilibrium column: F_z L / k_beta = 1.60006e7 / m with L = 2.5 m)
longitudinal_damping_nm_s_per_rad: 10.0  # [N m s/rad] 7d.f CSBETA (Shimmy-4-DoF-new); not in the Hopf curves
longitudinal_inertia_kg_m2: 300.0  # [kg m^2] 7d.f IY (Shimmy-4-DoF-new); not in the Hopf curves
