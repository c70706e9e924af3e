!---------------------------------------------------------------------------------------------
! AUTO-07p equation file: the 5-DOF nose-landing-gear shimmy model of
! "Effect of Gyroscopic Couple on Aircraft Landing Gear Shimmy" (Defence Science Journal 2023),
! written from the paper's equations (8), (10)-(15), (18) with the typo resolutions of the
! project's model notes (eq 15: +K_s; n = e in eq 8; x_t = z_t in eq 10; the fourth term of
! eq 12 is z_t_dot; eqs 16/18 without "= 0"). Independent of the Python model: shares no code.
!
! Beyond the paper, as the project has them: the Magic Formula side force
! F_R = D sin(C atan(B alpha)), D = mu F_z, B C D = c_1 + c_2 F_z, and dry friction in the
! torsion, M_f tanh(psi_dot / w_r).
!
! State U (9): psi, psi_dot, delta, delta_dot, z_t, z_t_dot, z_s, z_s_dot, alpha.
! Flat runway: q = q_dot = 0.
!
! PAR(1)  v, forward speed, m/s (the continuation parameter)
! PAR(2)  tire law: 0 = paper cubic (eq 10), 1 = Magic Formula
! PAR(3)  M_f, dry friction moment, N m;  PAR(4)  w_r, its smoothing rate, rad/s
! PAR(5), PAR(6)  output: max and min of psi over the orbit, rad (PVLS)
! PAR(11) the period (AUTO's own)
! PAR(15..45) the gear, in the order of GEAR_NAMES in scripts/run_auto.py (SI units, rad)
!---------------------------------------------------------------------------------------------

SUBROUTINE FUNC(NDIM, U, ICP, PAR, IJAC, F, DFDU, DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM, NDIM), DFDP(NDIM, *)

  DOUBLE PRECISION, PARAMETER :: G = 9.80665D0
  DOUBLE PRECISION :: V, MTOW, FRAC, MU_, MS, R, KT, CT, KS, CS, SIG, A, E, TAU, LG, B
  DOUBLE PRECISION :: ALAT, IZ, IX, KPSI, CPSI, KDEL, CDEL, IPW, IPT, C1, C2, C3, FMU, SHAPE
  DOUBLE PRECISION :: GTILT, GSWIV, GVERT, MF, WR
  DOUBLE PRECISION :: PSI, PSID, DEL, DELD, ZT, ZTD, ZS, ZSD, ALPHA
  DOUBLE PRECISION :: FZ0, K1, K2, K3, EEFF, THETA, FR, FV, FS, FZ, D, BB, STIFF
  DOUBLE PRECISION :: MTILT, MSWIV, MVERT

  V = PAR(1)
  MF = PAR(3)
  WR = PAR(4)
  MTOW = PAR(15); FRAC = PAR(16); MU_ = PAR(17); R = PAR(18)
  KT = PAR(19); CT = PAR(20); KS = PAR(21); CS = PAR(22)
  SIG = PAR(23); A = PAR(24); E = PAR(25); TAU = PAR(26); LG = PAR(27); B = PAR(28)
  ALAT = PAR(29); IZ = PAR(30); IX = PAR(31)
  KPSI = PAR(32); CPSI = PAR(33); KDEL = PAR(34); CDEL = PAR(35)
  IPW = PAR(36); IPT = PAR(37); C1 = PAR(38); C2 = PAR(39); C3 = PAR(40)
  FMU = PAR(41); SHAPE = PAR(42)
  GTILT = PAR(43); GSWIV = PAR(44); GVERT = PAR(45)

  PSI = U(1); PSID = U(2); DEL = U(3); DELD = U(4)
  ZT = U(5); ZTD = U(6); ZS = U(7); ZSD = U(8); ALPHA = U(9)

  MS = FRAC * MTOW                                 ! section 2: 20 % of the MTOW
  FZ0 = MS * G                                     ! static tire load
  K1 = C1 + C2 * FZ0                               ! eq (10)
  K2 = C2 * KT
  K3 = C3
  EEFF = E * COS(TAU) + (R + E * SIN(TAU)) * TAN(TAU)   ! eq (13)
  THETA = PSI * COS(TAU)                           ! swivel angle

  ! eq (11): vertical force at the wheel centre, q = 0
  FS = CS * (ZSD - ZTD) + KS * (ZS - ZT)
  FV = KT * (-ALAT * TAU * PSI - ZT) + FS

  ! lateral tire force
  IF (PAR(2) < 0.5D0) THEN
    FR = K1 * ALPHA + K2 * (ALAT * TAU * PSI + ZT) * ALPHA + K3 * ALPHA**3   ! eq (10)
  ELSE
    FZ = MAX(FZ0 + KT * (ALAT * TAU * PSI + ZT), 0.D0)   ! the load eq (10) implies
    D = FMU * FZ
    STIFF = C1 + C2 * FZ
    IF (D > 0.D0 .AND. STIFF > 0.D0) THEN
      BB = STIFF / (SHAPE * D)
      FR = D * SIN(SHAPE * ATAN(BB * ALPHA))
    ELSE
      FR = 0.D0
    END IF
  END IF

  ! gyroscopic couples, eqs (5)-(7), each switched by its flag (1 on, 0 off)
  MTILT = GTILT * (V / R) * IPW * PSID             ! (5) tilting
  MSWIV = GSWIV * (V / R) * IPW * DELD             ! (6) swivelling
  MVERT = GVERT * (V / R) * (IPT / B) * ZTD        ! (7) vertical tire deformation

  F(1) = PSID
  ! eq (8), with dry friction
  F(2) = -(CPSI * PSID + KPSI * PSI + MF * TANH(PSID / WR) + MVERT + MSWIV &
           + FR * (R * TAU + E) - FV * ALAT * TAU) / IZ
  F(3) = DELD
  ! eq (12)
  F(4) = -(CDEL * DELD + KDEL * DEL - MVERT - MTILT - FV * EEFF * SIN(THETA) &
           + LG * FR * COS(THETA) * COS(TAU)) / IX
  F(5) = ZTD
  ! eq (14), q = q_dot = 0
  F(6) = -(-CS * (ZSD - ZTD) + CT * ZTD - KS * (ZS - ZT) + KT * ZT - MTILT / B - MSWIV / B &
           + KT * ALAT * TAU * PSI) / MU_
  F(7) = ZSD
  ! eq (15), spring sign from eq (3)
  F(8) = -(CS * (ZSD - ZTD) + KS * (ZS - ZT)) / MS
  ! eq (18)
  F(9) = -(V / SIG) * ALPHA + (V / SIG) * PSI + (A / SIG) * PSID + (LG / SIG) * DELD
END SUBROUTINE FUNC

SUBROUTINE STPNT(NDIM, U, PAR, T)
  ! straight rolling, x = 0, is an equilibrium at every speed; the gear comes in PAR (c-file)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(IN) :: T
  U(1:NDIM) = 0.D0
END SUBROUTINE STPNT

SUBROUTINE PVLS(NDIM, U, PAR)
  ! PAR(5), PAR(6): the largest and smallest psi over the orbit (mesh points)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM, *)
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
