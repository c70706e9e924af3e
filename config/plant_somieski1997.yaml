# torsional nose gear with a stretched-string tire (Somieski type)
# source: Somieski, Aerosp. Sci. Technol. 1(8):545-555 (1997), equations as Thota et al. use them; values from the DST Matlab parameterset.m (paper not read)
# (shimmy_ros plant somieski1997: docs/plants_and_charts.md)
model: somieski1997
contact_half_length_m: 0.1  # [m] DST Matlab/parameterset.m parameters(1) a
caster_length_m: 0.12  # [m] DST Matlab/parameterset.m parameters(2) e
yaw_inertia_kg_m2: 1.0  # [kg m^2] DST Matlab/parameterset.m parameters(3) Iz
vertical_force_n: 54985.3  # [N] DST Matlab/parameterset.m parameters(4) Fz
torsional_stiffness_nm_per_rad: 100000.0  # [N m/rad] DST Matlab/parameterset.m parameters(5) c = -1e5 (moment +c psi)
cornering_coefficient_per_rad: 20.0  # [1/rad] DST Matlab/parameterset.m parameters(6) cFa
aligning_coefficient_m_per_rad: -2.0  # [m/rad] DST Matlab/parameterset.m parameters(7) cMa
torsional_damping_nm_s_per_rad: 45.0  # [N m s/rad] DST Matlab/parameterset.m parameters(8) k = -45 (moment +k psi_dot)
tread_damping_nm2_per_rad: 270.0  # [N m^2/rad] DST Matlab/parameterset.m parameters(9) kappa = -270 (moment +kappa psi_dot / V)
relaxation_length_m: 0.3  # [m] DST Matlab/parameterset.m parameters(10) sigma
aligning_limit_rad: 0.17453292519943295  # [rad] DST Matlab/parameterset.m parameters(11) alphag
side_force_limit_rad: 0.08726646259971647  # [rad] DST Matlab/parameterset.m parameters(12) delta
