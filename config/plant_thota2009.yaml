# torsion and lateral bending nose gear with rake and a stretched-string tire
# source: Thota, Krauskopf, Lowenberg, Nonlinear Dyn 57:455-467 (2009); equations and values from their AUTO file 5d.f (Dynamical Systems Toolbox V2)
# (shimmy_ros plant thota2009: docs/plants_and_charts.md)
model: thota2009
caster_length_m: 0.16  # [m] 5d.f STPNT PAR(1)
torsional_damping_nm_s_per_rad: 110.0  # [N m s/rad] 5d.f STPNT PAR(3)
vertical_force_n: 60000.0  # [N] 5d.f STPNT PAR(4)
contact_half_length_m: 0.1  # [m] 5d.f STPNT PAR(5)
torsional_stiffness_nm_per_rad: 300000.0  # [N m/rad] 5d.f STPNT PAR(6)
tread_damping_nm2_per_rad: 570.0  # [N m^2/rad] 5d.f STPNT PAR(7)
rake_angle_rad: 0.2571  # [rad] 5d.f STPNT PAR(8)
bending_stiffness_nm_per_rad: 3240000.0  # [N m/rad] 5d.f STPNT PAR(9)
bending_damping_nm_s_per_rad: 1.0  # [N m s/rad] 5d.f STPNT PAR(10) (0.01E+2)
yaw_inertia_kg_m2: 100.0  # [kg m^2] 5d.f FUNC constant IZ
bending_inertia_kg_m2: 600.0  # [kg m^2] 5d.f FUNC constant IX
aligning_coefficient_m_per_rad: 1.0  # [m/rad] 5d.f FUNC constant CMA
relaxation_length_m: 0.3  # [m] 5d.f FUNC constant SIGMA
aligning_limit_rad: 0.17453292519943295  # [rad] 5d.f FUNC constant ALPHAG (10 deg)
wheel_radius_m: 0.362  # [m] 5d.f FUNC constant in EEFF
gear_length_m: 2.5  # [m] 5d.f FUNC constant HLG
side_force_factor_per_rad: 0.01  # [1/rad] 5d.f FUNC constant in FY (0.01)
