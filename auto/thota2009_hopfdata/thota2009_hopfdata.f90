!---------------------------------------------------------------------------------------------
! AUTO-07p equation file: torsion, lateral and longitudinal bending of a raked nose gear with a
! stretched-string tire, the variant of Thota, Krauskopf & Lowenberg (Nonlinear Dyn 57:455-467,
! 2009) that produced the Dynamical Systems Toolbox V2 data file AUTO/hopfdata.m. Written from
! the equations of the authors' 7-state AUTO file 7d.f (Shimmy-4-DoF-new, read as a reference:
! rake seen by the wheel tau + beta, the torsion term F_z sin(tau + beta) e_eff sin(theta)) with
! the lateral side-force moment of Matlab/odefile1.m (signed +, without cos(delta)), as
! docs/plants_and_charts.md ("Which model hopfdata.m is of") states them; its constants become
! parameters here. It shares no code with the Python plant
! shimmy_ros/core/plants/thota_hopfdata.py. With tau_b = tau + beta, theta = psi cos(tau_b):
!
!   torsion:  I_z psi'' = -k_psi psi - c psi' - e_eff F_y + M_z - kappa cos(tau_b) psi' / V
!                         + F_z sin(tau_b) e_eff sin(theta)
!   lateral:  I_x delta'' = -k_delta delta - c_delta delta' + F_y cos(theta) L cos(tau_b)
!                           + F_z e_eff sin(theta)
!   longit.:  I_y beta'' = -k_beta beta - c_beta beta' - F_y sin(theta) L cos(tau_b)
!                          + F_z L sin(tau_b)
!   string:   lambda' = V sin(theta) + (e_eff - a) psi' cos(theta) cos(tau_b)
!                       - (V / sigma) lambda cos(theta) + L cos(delta) delta'
!   alpha = atan(lambda / sigma), e_eff = e cos(tau_b) + (R + e sin(tau_b)) tan(tau_b)
!   F_y = k_F F_z atan(7 tan alpha) cos(0.95 atan(7 tan alpha))
!   M_z = -c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g) for |alpha| <= alpha_g, else 0
!
! Straight rolling is not zero: psi = delta = lambda = 0 and k_beta beta = F_z L sin(tau + beta)
! (the start, U(5), is given by the constants file; AUTO keeps it solved along the branches).
! pi is the exact value here (7d.f writes 3.1415926).
! State U (7): psi, psi_dot, delta, delta_dot, beta, beta_dot (rad, rad/s), lambda (m).
! PAR(1)  V, forward speed, m/s
! PAR(5), PAR(6)  output: max and min of psi over the orbit, rad (PVLS)
! PAR(11) the period (AUTO's own)
! PAR(15..34) e, c, F_z, a, k_psi, kappa, tau, k_delta, c_delta, I_z, I_x, c_M, sigma,
!             alpha_g, R, L, k_F, k_beta, c_beta, I_y (SI units, rad), in the order of the
!             plant's parameters (scripts/run_auto.py writes them)
!---------------------------------------------------------------------------------------------

SUBROUTINE FUNC(NDIM, U, ICP, PAR, IJAC, F, DFDU, DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM, NDIM), DFDP(NDIM, *)
  DOUBLE PRECISION, PARAMETER :: PI = 3.141592653589793D0
  DOUBLE PRECISION :: SPEED, TRAIL, CTORS, FZ, HALF, KPSI, KAPPA, RAKE, KDEL, CDEL, IZ, IX
  DOUBLE PRECISION :: CMA, SIGMA, ALPHAG, RADIUS, HLG, KF, KBETA, CBETA, IY
  DOUBLE PRECISION :: PSI, PSID, DEL, DELD, BETA, BETAD, LAMBDA
  DOUBLE PRECISION :: TAUB, EEFF, THETA, ALPHA, SHAPE, FY, MZ

  SPEED = PAR(1)
  TRAIL = PAR(15); CTORS = PAR(16); FZ = PAR(17); HALF = PAR(18); KPSI = PAR(19)
  KAPPA = PAR(20); RAKE = PAR(21); KDEL = PAR(22); CDEL = PAR(23); IZ = PAR(24)
  IX = PAR(25); CMA = PAR(26); SIGMA = PAR(27); ALPHAG = PAR(28); RADIUS = PAR(29)
  HLG = PAR(30); KF = PAR(31); KBETA = PAR(32); CBETA = PAR(33); IY = PAR(34)
  PSI = U(1); PSID = U(2); DEL = U(3); DELD = U(4); BETA = U(5); BETAD = U(6)
  LAMBDA = U(7)

  TAUB = RAKE + BETA
  EEFF = TRAIL * COS(TAUB) + (RADIUS + TRAIL * SIN(TAUB)) * TAN(TAUB)
  THETA = PSI * COS(TAUB)
  ALPHA = ATAN(LAMBDA / SIGMA)
  SHAPE = ATAN(7.D0 * TAN(ALPHA))
  FY = KF * FZ * SHAPE * COS(0.95D0 * SHAPE)
  MZ = 0.D0
  IF (ABS(ALPHA) <= ALPHAG) MZ = -FZ * CMA * (ALPHAG / PI) * SIN(PI * ALPHA / ALPHAG)

  F(1) = PSID
  F(2) = (-KPSI * PSI - CTORS * PSID - EEFF * FY + MZ - KAPPA * COS(TAUB) * PSID / SPEED &
          + FZ * SIN(TAUB) * EEFF * SIN(THETA)) / IZ
  F(3) = DELD
  F(4) = (-KDEL * DEL - CDEL * DELD + FY * COS(THETA) * HLG * COS(TAUB) &
          + FZ * EEFF * SIN(THETA)) / IX
  F(5) = BETAD
  F(6) = (-KBETA * BETA - CBETA * BETAD - FY * SIN(THETA) * HLG * COS(TAUB) &
          + FZ * HLG * SIN(TAUB)) / IY
  F(7) = SPEED * SIN(THETA) + (EEFF - HALF) * PSID * COS(THETA) * COS(TAUB) &
         - (SPEED / SIGMA) * LAMBDA * COS(THETA) + HLG * COS(DEL) * DELD
END SUBROUTINE FUNC

SUBROUTINE STPNT(NDIM, U, PAR, T)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(IN) :: T
  ! straight rolling is bent (beta = U(5) /= 0): AUTO calls STPNT before it sets the constants
  ! file's PAR, so the constants give the start, U = {5: beta} with k_beta beta =
  ! F_z L sin(tau + beta) (scripts/run_auto.py solves it); the rest are zero
  U(1:NDIM) = 0.D0
END SUBROUTINE STPNT

SUBROUTINE PVLS(NDIM, U, PAR)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: PAR(*)
  DOUBLE PRECISION, EXTERNAL :: GETP
  PAR(5) = GETP('MAX', 1, U)
  PAR(6) = GETP('MIN', 1, U)
END SUBROUTINE PVLS

SUBROUTINE BCND
END SUBROUTINE BCND

SUBROUTINE ICND
END SUBROUTINE ICND

SUBROUTINE FOPT
END SUBROUTINE FOPT
