!---------------------------------------------------------------------------------------------
! AUTO-07p equation file: the towed (castered) wheel on a torsionally elastic king-pin with a
! relaxation-length tire (straight tangent), the classic towed-wheel shimmy problem (Pacejka,
! Tyre and Vehicle Dynamics, ch. 5), written from its equations, sharing no code with the
! Python plant shimmy_ros/core/plants/towed_wheel.py:
!
!   yaw:        I psi'' = -k psi - c psi' - e F - M,   M = (C_M / C_F) F (pneumatic trail)
!   tire:       sigma alpha' = V sin(psi) + (e - a) psi' cos(psi) - V alpha
!   side force: F = F_max tanh(C_F alpha / F_max)
!
! State U (3): psi (rad), psi_dot (rad/s), alpha (rad).
! PAR(1)  V, forward speed, m/s
! PAR(5), PAR(6)  output: max and min of psi over the orbit, rad (PVLS)
! PAR(11) the period (AUTO's own)
! PAR(15..23) the wheel: I, k, c, e, a, sigma, C_F, C_M, F_max (SI units, rad), in the order
!             of the plant's parameters (scripts/run_auto.py writes them)
!---------------------------------------------------------------------------------------------

SUBROUTINE FUNC(NDIM, U, ICP, PAR, IJAC, F, DFDU, DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM, NDIM), DFDP(NDIM, *)
  DOUBLE PRECISION :: SPEED, INERTIA, KSTIFF, CDAMP, TRAIL, HALF, RELAX, CF, CM, FMAX
  DOUBLE PRECISION :: SWIVEL, RATE, SLIP, SIDE, ALIGN

  SPEED = PAR(1)
  INERTIA = PAR(15); KSTIFF = PAR(16); CDAMP = PAR(17); TRAIL = PAR(18); HALF = PAR(19)
  RELAX = PAR(20); CF = PAR(21); CM = PAR(22); FMAX = PAR(23)
  SWIVEL = U(1); RATE = U(2); SLIP = U(3)

  SIDE = FMAX * TANH(CF * SLIP / FMAX)
  ALIGN = (CM / CF) * SIDE
  F(1) = RATE
  F(2) = (-KSTIFF * SWIVEL - CDAMP * RATE - TRAIL * SIDE - ALIGN) / INERTIA
  F(3) = (SPEED * SIN(SWIVEL) + (TRAIL - HALF) * RATE * COS(SWIVEL) - SPEED * SLIP) / RELAX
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
