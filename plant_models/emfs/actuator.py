"""Electro-hydraulic servo actuator of the EMFS (IGV / PTS): seed 003 section IV.A.3, eqs (29)-(34).

A single-rod cylinder: the cap side A (area A_A = pi/4 D_A^2) is fed from the valve's outlet node x
through the throttle (Q_th), the rod side B (A_B = pi/4 (D_A^2 - D_B^2)) directly from ports c/d
(Q_B = Q_c - Q_d, eq 28). Y is measured from the retracted stop, positive extending::

    Q_th - A_A Y' - (P_A - P_B)/R_i = (V_A + A_A Y) / B  dP_A/dt          (30)
    Q_B + A_B Y' + (P_A - P_B)/R_i = (V_B - A_B Y) / B  dP_B/dt           (29)
    m_p Y'' = P_A A_A - P_B A_B - f_p Y' - F_Aseat - F_Load + W_p        (33)
    F_Aseat = k_seat Y + f_seat Y' (Y <= 0),  k_seat (Y - Y_max) + f_seat Y' (Y >= Y_max)   (34)

Signs: (30) is printed with ``V_A - A_A Y`` and (29) with ``- Q_B``; the cap volume grows as the
piston extends, and Q_B of (28) is the net flow into the rod side, so both are written as above.
V_A is the cap-side volume at Y = 0 (dead volume and line), V_B the rod-side volume at Y = 0 (so
``V_B - A_B Y_max`` is its dead volume). (34) is applied as a compressive contact only (it never
pulls the piston back onto a stop). F_Load > 0 opposes extension.

This module's packed entries are ``p[NP_START:NP_END]`` of the subsystem vector (SI); the bulk
modulus is the valve's (:data:`plant_models.emfs.servo_valve.P_BULK`).
"""

from __future__ import annotations

import math

from plant_models.emfs import servo_valve
from plant_models.emfs.servo_valve import P_BULK
from plant_models.emfs.solenoid import FMA
from plant_models.integrators import FloatArray, kernel
from rig.errors import ConfigError
from rig.model import Params

NP_START = servo_valve.NP_END
P_AA = NP_START + 0  # cap-side area A_A [m^2]
P_AB = NP_START + 1  # rod-side area A_B [m^2]
P_VA = NP_START + 2  # cap-side volume at Y = 0, V_A [m^3]
P_VB = NP_START + 3  # rod-side volume at Y = 0, V_B [m^3]
P_YMAX = NP_START + 4  # stroke Y_max [m]
P_MP = NP_START + 5  # moving mass m_p [kg]
P_FP = NP_START + 6  # viscous damping f_p [N s/m]
P_GI = NP_START + 7  # internal leakage conductance 1 / R_i [m^3/(Pa s)]
P_KST = NP_START + 8  # end-stop stiffness [N/m]
P_FST = NP_START + 9  # end-stop damping [N s/m]
P_WP = NP_START + 10  # weight along the axis W_p [N]
P_INV_MP = NP_START + 11  # 1 / m_p [1/kg]
NP_END = NP_START + 12


@kernel(fastmath=FMA)
def leakage(pa: float, pb: float, p: FloatArray) -> float:
    """Internal leakage A -> B past the piston, (P_A - P_B) / R_i [m^3/s]."""
    return float((pa - pb) * p[P_GI])


@kernel(fastmath=FMA)
def cap_pressure_rate(pa: float, pb: float, y: float, vy: float, qth: float, p: FloatArray) -> float:
    """(30) dP_A/dt [Pa/s]; qth [m^3/s] into the cap side."""
    return float(p[P_BULK] / (p[P_VA] + p[P_AA] * y) * (qth - p[P_AA] * vy - leakage(pa, pb, p)))


@kernel(fastmath=FMA)
def rod_pressure_rate(pa: float, pb: float, y: float, vy: float, qb: float, p: FloatArray) -> float:
    """(29) dP_B/dt [Pa/s]; qb = Q_c - Q_d [m^3/s] into the rod side."""
    return float(p[P_BULK] / (p[P_VB] - p[P_AB] * y) * (qb + p[P_AB] * vy + leakage(pa, pb, p)))


@kernel(fastmath=FMA)
def stop_force(y: float, vy: float, p: FloatArray) -> float:
    """(34) F_Aseat [N]: <= 0 on the retracted stop, >= 0 on the extended one, 0 between."""
    if y <= 0.0:
        return float(min(0.0, p[P_KST] * y + p[P_FST] * vy))
    if y >= p[P_YMAX]:
        return float(max(0.0, p[P_KST] * (y - p[P_YMAX]) + p[P_FST] * vy))
    return 0.0


@kernel(fastmath=FMA)
def piston_force(pa: float, pb: float, y: float, vy: float, f_load: float, p: FloatArray) -> float:
    """(33) net force on the piston [N]; f_load [N] opposes extension."""
    return float(pa * p[P_AA] - pb * p[P_AB] - p[P_FP] * vy - stop_force(y, vy, p) - f_load + p[P_WP])


def pack_into(params: Params, p: FloatArray, gravity: float) -> None:
    """Write this module's entries of ``p`` (SI) from the YAML (engineering units there)."""
    mm = 1e-3
    da = mm * params.number("bore_diameter_mm", minimum=1.0)
    db = mm * params.number("rod_diameter_mm", minimum=0.0)
    if db >= da:
        raise ConfigError(
            f'{params.origin}: expected parameter "rod_diameter_mm" less than bore_diameter_mm '
            f"{da / mm}, but got {db / mm}."
        )
    p[P_AA] = 0.25 * math.pi * da * da  # (31)
    p[P_AB] = 0.25 * math.pi * (da * da - db * db)  # (32)
    p[P_YMAX] = mm * params.number("stroke_mm", minimum=1.0)
    p[P_VA] = 1e-6 * params.number("cap_dead_volume_cm3", minimum=1e-3)
    p[P_VB] = 1e-6 * params.number("rod_dead_volume_cm3", minimum=1e-3) + p[P_AB] * p[P_YMAX]
    p[P_MP] = params.number("piston_mass_kg", minimum=1e-3)
    p[P_FP] = params.number("piston_damping_ns_per_m", minimum=0.0)
    p[P_GI] = 1.0 / params.number("internal_leakage_resistance_pa_s_per_m3", minimum=1e6)
    p[P_KST] = 1e3 * params.number("stop_stiffness_n_per_mm", minimum=0.0)
    p[P_FST] = params.number("stop_damping_ns_per_m", minimum=0.0)
    p[P_WP] = p[P_MP] * gravity
    p[P_INV_MP] = 1.0 / p[P_MP]
