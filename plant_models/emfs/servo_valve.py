"""Servo-proportional valve with hydraulic amplifier of the EMFS: seed 003 section IV.A.2, eqs (7)-(28).

The spool's inner bore is the amplifier (Fig 3, Fig 8): supply oil enters through the fixed inlet
orifice A_1 into the amplifier chamber (pressure P_v) and leaves through the variable nozzle at the
spool end, whose curtain area is set by the gap to the solenoid core::

    Q_1 = C_d A_1 sqrt(2/rho (P_1 - P_v)),  A_1 = pi/4 d_1^2                      (7), (8)
    Q_2 = C_d A_n sqrt(2/rho (P_v - P_0)),  A_n = min(pi d_n gap, pi/4 d_n^2)    (7)
    gap = x_i + x_c - x_s                                                       (9)
    Q_1 - Q_2 + A_s x_s' = (V_0 - A_s x_s) / B  dP_v/dt,  A_s = pi/4 (D_s^2 - D_a^2)   (10), (11)
    m_s x_s'' = P_1 A_r - P_v (A_s + A_2) - f_s x_s' - F_sseat - F_j - W_s + F_Gap   (12)

(7) prints A_1 in both flows; the nozzle flow uses A_n (the text under eq 7: "the other (A_n)
depends on the gap"). Follow-up: the core moving away (x_c up) opens the gap, P_v falls, the
supply pressure on the rear cap A_r pushes the spool after the core until the gap is back at the
value where Q_1 = Q_2 with P_v (A_s + A_2) = P_1 A_r; the spool tracks the core one to one.

Metering (Fig 9, eqs 15-26): positive x_s opens port b (supply -> outlet node x -> throttle ->
cap side A) and port d (rod side B -> return), so the actuator extends; negative x_s opens a
(x -> return) and c (supply -> B), so it retracts. Every port has the radial clearance area
``A_rc = pi (D_s + c) c``; an open one adds ``A_xs = n_p A_xs_p``, the circular segment of each of
the n_p round ports of radius r_p uncovered by the spool edge (zero lap)::

    A_xs_p = 1/2 r_p^2 (theta - sin theta),  theta = 2 arccos((r_p - |x_s|) / r_p)   (24), (25)

(25) prints ``theta = arccos(...)``: that is half the segment's central angle (at |x_s| = r_p the
printed form gives 0.29 r_p^2 instead of the half circle pi r_p^2 / 2), so theta here is twice it.
For |x_s| >= 2 r_p the port is fully open, ``pi r_p^2``.

Jet reaction (14): ``rho Q^2 / (C_c A)`` for each metering edge, pushing to close it. Written for
all four edges at once, ``F_j = rho/C_c (Q_b^2/A_b + Q_d^2/A_d - Q_a^2/A_a - Q_c^2/A_c)``, which is
(14) for the open pair (the printed second case, for x_s < 0, has lost its sign) plus the small
opposite jets of the clearance flows of the covered pair; this keeps F_j continuous at x_s = 0.
With ``Q = C_d A sqrt(2 dp/rho)``, ``rho Q^2 / (C_c A) = 2 C_d^2 / C_c A dp``: no division.

Orifices are sign-aware, ``Q = C_d A sqrt(2/rho) sign(dp) sqrt(|dp|)`` exactly above
``laminar_dp_bar`` and a cubic of equal value and slope below it (:func:`orifice`: smooth at
dp = 0, one square root, no division). ``F_Gap`` (core on the nozzle, gap <= 0) and the spool stops (13) are
compressive spring-dampers. (20): ``C_d = C_c = pi / (pi + 2) = 0.611``.

This module's packed entries are ``p[NP_START:NP_END]`` of the subsystem vector (SI).
"""

from __future__ import annotations

import math

from plant_models.emfs import solenoid
from plant_models.emfs.solenoid import FMA
from plant_models.integrators import FloatArray, kernel
from rig.errors import ConfigError
from rig.model import Params

PA_PER_BAR = 1.0e5

NP_START = solenoid.NP
P_KN = NP_START + 0  # C_d sqrt(2 / rho) [m/s / sqrt(Pa)]
P_A1 = NP_START + 1  # amplifier inlet orifice area A_1 [m^2]
P_PIDN = NP_START + 2  # pi d_n: nozzle curtain area per unit gap [m]
P_A2 = NP_START + 3  # nozzle bore area A_2 [m^2] (also the largest nozzle area)
P_XI = NP_START + 4  # x_i of (9) [m]
P_AS = NP_START + 5  # spool annulus A_s [m^2]
P_AR = NP_START + 6  # rear cap area A_r [m^2]
P_V0 = NP_START + 7  # amplifier volume V_0 [m^3]
P_MS = NP_START + 8  # spool mass m_s [kg]
P_FS = NP_START + 9  # spool damping f_s [N s/m]
P_XSMAX = NP_START + 10  # spool stops at +-x_smax [m]
P_KSS = NP_START + 11  # spool stop stiffness [N/m]
P_FSS = NP_START + 12  # spool stop damping [N s/m]
P_RP = NP_START + 13  # port radius r_p [m]
P_NPORT = NP_START + 14  # ports per outlet n_p [-]
P_ARC = NP_START + 15  # radial clearance area A_rc [m^2]
P_CJ = NP_START + 16  # jet force factor 2 C_d^2 / C_c [-]
P_ATH = NP_START + 17  # throttle orifice area A_th [m^2]
P_VX = NP_START + 18  # outlet volume V_x [m^3]
P_BULK = NP_START + 19  # bulk modulus B [Pa]
P_RHO = NP_START + 20  # fuel density [kg/m^3]
P_DLAM = NP_START + 21  # laminar transition pressure dp_lam [Pa]
P_WS = NP_START + 22  # spool weight along the axis W_s [N]
P_KG = NP_START + 23  # core-nozzle contact stiffness [N/m]
P_FG = NP_START + 24  # core-nozzle contact damping [N s/m]
P_PMIN = NP_START + 25  # cavitation clamp of every pressure [Pa, gauge]
P_INV_MS = NP_START + 26  # 1 / m_s [1/kg]
P_BVX = NP_START + 27  # B / V_x [Pa/m^3]
P_OA = NP_START + 28  # laminar orifice law: 5 / (4 sqrt(dp_lam)) [1/sqrt(Pa)]
P_OB = NP_START + 29  # laminar orifice law: 1 / (4 dp_lam^2 sqrt(dp_lam)) [Pa^-5/2]
P_INV_RP = NP_START + 30  # 1 / r_p [1/m]
P_NR2 = NP_START + 31  # n_p r_p^2 [m^2]
NP_END = NP_START + 32


@kernel(fastmath=FMA)
def orifice(dp: float, p: FloatArray) -> float:
    """sign(dp) sqrt(|dp|) [sqrt(Pa)], laminar below dp_lam; the flow is Q = C_d A sqrt(2/rho) x this.

    For |dp| < dp_lam the cubic ``dp (5/4 - dp^2 / (4 dp_lam^2)) / sqrt(dp_lam)`` joins the square
    root with equal value and slope at +-dp_lam (smooth at dp = 0, monotonic, slope there
    5 / (4 sqrt(dp_lam))); above it the turbulent law is exact. One square root, no division.
    """
    if dp >= p[P_DLAM]:
        return math.sqrt(dp)
    if dp <= -p[P_DLAM]:
        return -math.sqrt(-dp)
    return float(dp * (p[P_OA] - p[P_OB] * dp * dp))


def orifice_dp(s: float, p: FloatArray) -> float:
    """Inverse of :func:`orifice`: the pressure drop [Pa] giving ``s`` [sqrt(Pa)]."""
    dlam = float(p[P_DLAM])
    if abs(s) >= math.sqrt(dlam):
        return math.copysign(s * s, s)
    lo, hi = -dlam, dlam
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if orifice(mid, p) < s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# (24)-(25) in the form the kernel evaluates: A_xs_p / r_p^2 = u^(3/2) G(u) for u = |x_s| / r_p in
# [0, 1], G a degree-8 Chebyshev fit of (alpha - cos(alpha) sin(alpha)) / u^(3/2), cos(alpha) = 1 - u
# (relative error < 1e-9; G(0) = 4 sqrt(2) / 3); for u in (1, 2) the complement pi - A(2 - u).
# One square root and nine multiply-adds instead of arccos and sin (a libm arccos call alone costs
# ~10 ns, a fifth of the substep's budget). tests/test_emfs_servo.py checks it against eq (24).
_SEG = (1.8856180827863132, -0.2828426514263873, -0.025255420745735575, -0.004894363969901615,
        -0.001335120360615909, -0.00015533833022315894, -0.0004551170799306331, 0.00023997765979410975,
        -0.0001237210952749499)


@kernel(fastmath=FMA)
def segment_fraction(u: float) -> float:
    """(24)-(25) uncovered fraction A_xs_p / r_p^2 of one round port, the edge u = h / r_p past its rim.

    ``1/2 (theta - sin theta)`` with ``theta = 2 arccos(1 - u)``: 0 at u = 0, pi/2 at u = 1, pi from u = 2.
    """
    if u <= 0.0:
        return 0.0
    if u >= 2.0:
        return math.pi
    v = u if u <= 1.0 else 2.0 - u
    v2 = v * v
    v4 = v2 * v2
    g = ((_SEG[0] + _SEG[1] * v) + (_SEG[2] + _SEG[3] * v) * v2
         + ((_SEG[4] + _SEG[5] * v) + (_SEG[6] + _SEG[7] * v) * v2) * v4 + _SEG[8] * v4 * v4)  # Estrin
    f = v * math.sqrt(v) * g
    return float(f if u <= 1.0 else math.pi - f)


@kernel(fastmath=FMA)
def port_segment_area(h: float, r: float) -> float:
    """(24)-(25) uncovered area [m^2] of one round port of radius r [m], the spool edge h [m] past its rim."""
    return float(r * r * segment_fraction(h / r))


@kernel(fastmath=FMA)
def port_opening_area(xs: float, p: FloatArray) -> float:
    """(23) A_xs = n_p A_xs_p [m^2]: the open outlet's ports uncovered by the spool at xs [m]."""
    return float(p[P_NR2] * segment_fraction(abs(xs) * p[P_INV_RP]))


@kernel(fastmath=FMA)
def port_areas(xs: float, p: FloatArray) -> tuple[float, float, float, float]:
    """(21)-(22) (A_a, A_b, A_c, A_d) [m^2]: b, d open for x_s > 0, a, c for x_s < 0; A_rc on all."""
    arc = p[P_ARC]
    a_open = arc + port_opening_area(xs, p)
    if xs > 0.0:
        return arc, a_open, arc, a_open
    return a_open, arc, a_open, arc


@kernel(fastmath=FMA)
def gap(xc: float, xs: float, p: FloatArray) -> float:
    """(9) nozzle-core gap [m]."""
    return float(p[P_XI] + xc - xs)


@kernel(fastmath=FMA)
def nozzle_area(g: float, p: FloatArray) -> float:
    """Variable nozzle area A_n [m^2]: curtain pi d_n gap, at most the nozzle bore, 0 in contact."""
    if g <= 0.0:
        return 0.0
    return float(min(p[P_PIDN] * g, p[P_A2]))


@kernel(fastmath=FMA)
def gap_force(g: float, dg: float, p: FloatArray) -> float:
    """F_Gap [N] of (4) and (12): core-nozzle contact for gap < 0, <= 0 (compressive only)."""
    if g >= 0.0:
        return 0.0
    return float(min(0.0, p[P_KG] * g + p[P_FG] * dg))


@kernel(fastmath=FMA)
def amplifier_flows(p1: float, p0: float, pv: float, g: float, p: FloatArray) -> tuple[float, float]:
    """(7) (Q_1, Q_2) [m^3/s]: inlet orifice and variable nozzle; pressures [Pa]."""
    q1 = p[P_KN] * p[P_A1] * orifice(p1 - pv, p)
    q2 = p[P_KN] * nozzle_area(g, p) * orifice(pv - p0, p)
    return q1, q2


@kernel(fastmath=FMA)
def amplifier_pressure_rate(q1: float, q2: float, xs: float, vs: float, p: FloatArray) -> float:
    """(10) dP_v/dt [Pa/s]."""
    return float(p[P_BULK] / (p[P_V0] - p[P_AS] * xs) * (q1 - q2 + p[P_AS] * vs))


@kernel(fastmath=FMA)
def valve_flows(xs: float, p1: float, p0: float, px: float, pb: float,
                p: FloatArray) -> tuple[float, float, float, float, float]:
    """(15)-(18), (14): (Q_a, Q_b, Q_c, Q_d [m^3/s], F_j [N], positive towards -x_s); pressures [Pa].

    Q_a: x -> return, Q_b: supply -> x, Q_c: supply -> rod side B, Q_d: B -> return.
    """
    aa, ab, ac, ad = port_areas(xs, p)
    sa = orifice(px - p0, p)
    sb = orifice(p1 - px, p)
    sc = orifice(p1 - pb, p)
    sd = orifice(pb - p0, p)
    kn = p[P_KN]
    fj = p[P_CJ] * (ab * sb * sb + ad * sd * sd - aa * sa * sa - ac * sc * sc)
    return kn * aa * sa, kn * ab * sb, kn * ac * sc, kn * ad * sd, fj


@kernel(fastmath=FMA)
def throttle_flow(px: float, pa: float, p: FloatArray) -> float:
    """(19) Q_th [m^3/s], outlet node x -> cap side A through the throttle (short tube, C_d as printed)."""
    return float(p[P_KN] * p[P_ATH] * orifice(px - pa, p))


@kernel(fastmath=FMA)
def outlet_pressure_rate(qa: float, qb: float, qth: float, p: FloatArray) -> float:
    """(27) dP_x/dt [Pa/s]."""
    return float(p[P_BVX] * (qb - qa - qth))


@kernel(fastmath=FMA)
def spool_stop_force(xs: float, vs: float, p: FloatArray) -> float:
    """(13) F_sseat [N], compressive spring-damper at the stops -x_smax (<= 0) and +x_smax (>= 0)."""
    xm = p[P_XSMAX]
    if xs <= -xm:
        return float(min(0.0, p[P_KSS] * (xs + xm) + p[P_FSS] * vs))
    if xs >= xm:
        return float(max(0.0, p[P_KSS] * (xs - xm) + p[P_FSS] * vs))
    return 0.0


@kernel(fastmath=FMA)
def spool_force(p1: float, pv: float, xs: float, vs: float, fj: float, f_gap: float,
                p: FloatArray) -> float:
    """(12) net force on the spool [N]."""
    return float(
        p1 * p[P_AR] - pv * (p[P_AS] + p[P_A2]) - p[P_FS] * vs - spool_stop_force(xs, vs, p) - fj
        - p[P_WS] + f_gap
    )


def pack_into(params: Params, p: FloatArray, gravity: float) -> None:
    """Write this module's entries of ``p`` (SI) from the YAML (engineering units there)."""
    cd = params.number("discharge_coefficient", minimum=0.1, maximum=1.0)
    cc = params.number("contraction_coefficient", minimum=0.1, maximum=1.0)
    rho = params.number("fuel_density_kg_m3", minimum=100.0, maximum=2000.0)
    mm = 1e-3
    p[P_KN] = cd * math.sqrt(2.0 / rho)
    p[P_A1] = 0.25 * math.pi * (mm * params.number("inlet_orifice_diameter_mm", minimum=1e-3)) ** 2
    dn = mm * params.number("nozzle_diameter_mm", minimum=1e-3)
    p[P_PIDN] = math.pi * dn
    p[P_A2] = 0.25 * math.pi * dn * dn
    p[P_XI] = mm * params.number("initial_gap_mm", minimum=-10.0, maximum=10.0)
    ds = mm * params.number("spool_diameter_mm", minimum=0.1)
    da = mm * params.number("amplifier_bore_diameter_mm", minimum=0.0)
    if da >= ds:
        raise ConfigError(
            f'{params.origin}: expected parameter "amplifier_bore_diameter_mm" less than spool_diameter_mm '
            f"{ds / mm}, but got {da / mm}."
        )
    p[P_AS] = 0.25 * math.pi * (ds * ds - da * da)
    p[P_AR] = 0.25 * math.pi * (mm * params.number("rear_cap_diameter_mm", minimum=0.0)) ** 2
    p[P_V0] = 1e-6 * params.number("amplifier_volume_cm3", minimum=1e-4)
    p[P_MS] = 1e-3 * params.number("spool_mass_g", minimum=1e-3)
    p[P_FS] = params.number("spool_damping_ns_per_m", minimum=0.0)
    p[P_XSMAX] = mm * params.number("spool_stop_mm", minimum=1e-3)
    if p[P_AS] * p[P_XSMAX] >= 0.5 * p[P_V0]:
        raise ConfigError(f"{params.origin}: the spool stroke sweeps more than half the amplifier volume.")
    p[P_KSS] = 1e3 * params.number("spool_stop_stiffness_n_per_mm", minimum=0.0)
    p[P_FSS] = params.number("spool_stop_damping_ns_per_m", minimum=0.0)
    p[P_RP] = mm * params.number("port_radius_mm", minimum=1e-3)
    p[P_NPORT] = params.number("ports_per_outlet", minimum=1.0)
    p[P_INV_RP] = 1.0 / p[P_RP]
    p[P_NR2] = p[P_NPORT] * p[P_RP] ** 2
    c = 1e-6 * params.number("radial_clearance_um", minimum=0.0)
    p[P_ARC] = math.pi * (ds + c) * c  # (21)
    p[P_CJ] = 2.0 * cd * cd / cc
    p[P_ATH] = 0.25 * math.pi * (mm * params.number("throttle_diameter_mm", minimum=1e-3)) ** 2  # (26)
    p[P_VX] = 1e-6 * params.number("outlet_volume_cm3", minimum=1e-4)
    p[P_BULK] = 1e6 * params.number("bulk_modulus_mpa", minimum=1.0)
    p[P_RHO] = rho
    dlam = PA_PER_BAR * params.number("laminar_dp_bar", minimum=1e-6)
    p[P_DLAM] = dlam
    p[P_OA] = 1.25 / math.sqrt(dlam)
    p[P_OB] = 0.25 / (dlam * dlam * math.sqrt(dlam))
    p[P_WS] = p[P_MS] * gravity
    p[P_INV_MS] = 1.0 / p[P_MS]
    p[P_BVX] = p[P_BULK] / p[P_VX]
    p[P_KG] = 1e3 * params.number("nozzle_contact_stiffness_n_per_mm", minimum=0.0)
    p[P_FG] = params.number("nozzle_contact_damping_ns_per_m", minimum=0.0)
    p[P_PMIN] = PA_PER_BAR * params.number("min_pressure_bar", minimum=-1.0, maximum=0.0)
