!---------------------------------------------------------------------------------------------
! AUTO-07p equation file: torsion and lateral bending of a raked nose gear with a stretched-
! string tire, Thota, Krauskopf & Lowenberg, Nonlinear Dyn 57:455-467 (2009), written from
! the equations of the authors' AUTO file 5d.f (Dynamical Systems Toolbox V2, read as a
! reference; its constants become parameters here), sharing no code with the Python plant
! shimmy_ros/core/plants/thota2009.py. Swivel angle theta = psi cos(tau):
!
!   torsion: I_z psi'' = -k_psi psi - c psi' - e_eff F_y + M_z - kappa cos(tau) psi' / V
!                        + F_z sin(tau) e_eff sin(theta)
!   bending: I_x delta'' = -k_delta delta - c_delta delta'
!                          - F_y cos(theta) L cos(tau) cos(delta) + F_z e_eff sin(theta)
!   string:  lambda' = V sin(theta) + (e_eff - a) psi' cos(theta) cos(tau)
!                      - (V / sigma) lambda cos(theta) + L cos(delta) delta'
!   alpha = atan(lambda / sigma), e_eff = e cos(tau) + (R + e sin(tau)) tan(tau)
!   F_y = k_F F_z atan(7 tan alpha) cos(0.95 atan(7 tan alpha))
!   M_z = -c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g) for |alpha| <= alpha_g, else 0
!
! pi is the exact value here (5d.f writes 3.1415926).
! State U (5): psi (rad), psi_dot (rad/s), delta (rad), delta_dot (rad/s), lambda (m).
! PAR(1)  V, forward speed, m/s
! PAR(5), PAR(6)  output: max and min of psi over the orbit, rad (PVLS)
! PAR(11) the period (AUTO's own)
! PAR(15..31) e, c, F_z, a, k_psi, kappa, tau, k_delta, c_delta, I_z, I_x, c_M, sigma,
!             alpha_g, R, L, k_F (SI units, rad), in the order of the plant's parameters
!             (scripts/run_auto.py writes them)
!---------------------------------------------------------------------------------------------

SUBROUTINE FUNC(NDIM, U, ICP, PAR, IJAC, F, DFDU, DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM, NDIM), DFDP(NDIM, *)
  DOUBLE PRECISION, PARAMETER :: PI = 3.141592653589793D0
  DOUBLE PRECISION :: SPEED, TRAIL, CTORS, FZ, HALF, KPSI, KAPPA, RAKE, KDEL, CDEL, IZ, IX
  DOUBLE PRECISION :: CMA, SIGMA, ALPHAG, RADIUS, HLG, KF
  DOUBLE PRECISION :: PSI, PSID, DEL, DELD, LAMBDA, EEFF, THETA, ALPHA, SHAPE, FY, MZ

  SPEED = PAR(1)
  TRAIL = PAR(15); CTORS = PAR(16); FZ = PAR(17); HALF = PAR(18); KPSI = PAR(19)
  KAPPA = PAR(20); RAKE = PAR(21); KDEL = PAR(22); CDEL = PAR(23); IZ = PAR(24)
  IX = PAR(25); CMA = PAR(26); SIGMA = PAR(27); ALPHAG = PAR(28); RADIUS = PAR(29)
  HLG = PAR(30); KF = PAR(31)
  PSI = U(1); PSID = U(2); DEL = U(3); DELD = U(4); LAMBDA = U(5)

  EEFF = TRAIL * COS(RAKE) + (RADIUS + TRAIL * SIN(RAKE)) * TAN(RAKE)
  THETA = PSI * COS(RAKE)
  ALPHA = ATAN(LAMBDA / SIGMA)
  SHAPE = ATAN(7.D0 * TAN(ALPHA))
  FY = KF * FZ * SHAPE * COS(0.95D0 * SHAPE)
  MZ = 0.D0
  IF (ABS(ALPHA) <= ALPHAG) MZ = -FZ * CMA * (ALPHAG / PI) * SIN(PI * ALPHA / ALPHAG)

  F(1) = PSID
  F(2) = (-KPSI * PSI - CTORS * PSID - EEFF * FY + MZ - KAPPA * COS(RAKE) * PSID / SPEED &
          + FZ * SIN(RAKE) * EEFF * SIN(THETA)) / IZ
  F(3) = DELD
  F(4) = (-KDEL * DEL - CDEL * DELD - FY * COS(THETA) * HLG * COS(RAKE) * COS(DEL) &
          + FZ * EEFF * SIN(THETA)) / IX
  F(5) = SPEED * SIN(THETA) + (EEFF - HALF) * PSID * COS(THETA) * COS(RAKE) &
         - (SPEED / SIGMA) * LAMBDA * COS(THETA) + HLG * COS(DEL) * DELD
END SUBROUTINE FUNC

SUBROUTINE STPNT(NDIM, U, PAR, T)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(IN) :: T
  U(1:NDIM) = 0.D0                     ! straight rolling; the values come from the constants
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
