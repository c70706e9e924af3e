!---------------------------------------------------------------------------------------------
! AUTO-07p equation file: a torsional nose gear with a stretched-string tire, the model of
! Somieski (Aerosp. Sci. Technol. 1(8):545-555, 1997) as Thota, Krauskopf & Lowenberg use it,
! written from the equations of the Dynamical Systems Toolbox's Matlab files (somieski
! modelling; read as a reference), sharing no code with the Python plant
! shimmy_ros/core/plants/somieski1997.py. No rake, no lateral bending:
!
!   torsion:  I_z psi'' = -c psi - k psi' + M_z - e F_y - kappa psi' / V
!   string:   lambda' = V sin(psi) + (e - a) psi' cos(psi) - (V / sigma) lambda cos(psi)
!   slip:     alpha = atan(lambda / sigma)
!   F_y = c_F F_z alpha for |alpha| <= delta, c_F F_z delta sign(alpha) beyond (bilinear)
!   M_z = c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g) for |alpha| <= alpha_g, else 0
!
! State U (3): psi (rad), psi_dot (rad/s), lambda (m).
! PAR(1)  V, forward speed, m/s
! PAR(5), PAR(6)  output: max and min of psi over the orbit, rad (PVLS)
! PAR(11) the period (AUTO's own)
! PAR(15..26) a, e, I_z, F_z, c, c_F, c_M, k, kappa, sigma, alpha_g, delta (SI units, rad),
!             in the order of the plant's parameters (scripts/run_auto.py writes them)
!---------------------------------------------------------------------------------------------

SUBROUTINE FUNC(NDIM, U, ICP, PAR, IJAC, F, DFDU, DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM, NDIM), DFDP(NDIM, *)
  DOUBLE PRECISION, PARAMETER :: PI = 3.141592653589793D0
  DOUBLE PRECISION :: SPEED, HALF, TRAIL, IZ, FZ, KTORS, CFA, CMA, CTORS, KAPPA, SIGMA
  DOUBLE PRECISION :: ALPHAG, SATUR, PSI, PSID, LAMBDA, ALPHA, FY, MZ, MOMENT

  SPEED = PAR(1)
  HALF = PAR(15); TRAIL = PAR(16); IZ = PAR(17); FZ = PAR(18); KTORS = PAR(19)
  CFA = PAR(20); CMA = PAR(21); CTORS = PAR(22); KAPPA = PAR(23); SIGMA = PAR(24)
  ALPHAG = PAR(25); SATUR = PAR(26)
  PSI = U(1); PSID = U(2); LAMBDA = U(3)

  ALPHA = ATAN(LAMBDA / SIGMA)
  IF (ABS(ALPHA) > SATUR) THEN
    FY = CFA * FZ * SIGN(SATUR, ALPHA)
  ELSE
    FY = CFA * FZ * ALPHA
  END IF
  MZ = 0.D0
  IF (ABS(ALPHA) <= ALPHAG) MZ = CMA * FZ * (ALPHAG / PI) * SIN(PI * ALPHA / ALPHAG)
  MOMENT = -KTORS * PSI - CTORS * PSID + MZ - TRAIL * FY - KAPPA * PSID / SPEED
  F(1) = PSID
  F(2) = MOMENT / IZ
  F(3) = SPEED * SIN(PSI) + (TRAIL - HALF) * PSID * COS(PSI) - (SPEED / SIGMA) * LAMBDA * COS(PSI)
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
