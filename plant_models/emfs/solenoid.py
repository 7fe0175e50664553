"""Proportional solenoid of the EMFS servo-proportional valves: seed 003 section IV.A.1, eqs (1)-(6).

The coil is a resistor in series with a constant inductance, eq (2): the paper neglects the
``i dL/dt`` term of eq (1) for core travels below 1 mm each side::

    V_i = i R + L di/dt                                                      (2)
    F_M = k_si i                                                             (3)
    m_c x_c'' = F_M + F_P + F_seat - W_c - k_c (x_c + x_c0) - f_c x_c' - F_Gap   (4)
    F_P = P_v A_sc,  A_sc = pi/4 d_sc^2                                       (5)
    F_seat = k_seat |x_c| + f_seat |x_c'|   for x_c <= 0, else 0               (6)

``x_c`` is measured from the core's seat, positive away from it (the magnetic force and the nozzle
jet push the core that way, the spring pulls it back). Eq (6) is applied as a compressive contact
only, ``F_seat = max(0, -k_seat x_c - f_seat x_c')``: the printed ``|x_c'|`` would pull the core onto
the seat as it lifts off. ``F_Gap`` (the core touching the spool's nozzle) belongs to the valve
(:func:`plant_models.emfs.servo_valve.gap_force`); it is negative in contact, so ``-F_Gap`` pushes
the core away from the nozzle.

The spring preload ``x_c0`` is the valve's null adjustment: it is not in the YAML but calibrated by
:func:`plant_models.emfs.servo.pack` from the subsystem's null voltage.

Functions take scalars and the subsystem's packed parameter vector ``p`` (SI); this module's entries
are ``p[0:NP]``. Compiled by :func:`plant_models.integrators.kernel` (no reference counting).
"""

from __future__ import annotations

import math

from plant_models.integrators import FloatArray, kernel
from rig.model import Params

#: numba fast-math flags of every EMFS servo kernel: only ``contract`` (LLVM may fuse a * b + c into
#: one FMA instruction), which shortens the substep's dependency chains by ~12 %; no reassociation,
#: no approximate reciprocals or functions, so NaN/inf semantics and the ODE3 arithmetic are kept.
FMA = {"contract"}

# packed parameters (SI), p[0:NP] of the subsystem vector
P_R = 0  # coil resistance R [ohm]
P_L = 1  # coil inductance L [H]
P_KSI = 2  # current-force gain k_si [N/A]
P_MC = 3  # moving mass m_c [kg]
P_KC = 4  # spring stiffness k_c [N/m]
P_XC0 = 5  # spring initial compression x_c0 [m] (calibrated from the null voltage)
P_FC = 6  # viscous damping f_c [N s/m]
P_ASC = 7  # core area under the nozzle jet A_sc [m^2]
P_KSEAT = 8  # seat stiffness [N/m]
P_FSEAT = 9  # seat damping [N s/m]
P_WC = 10  # weight along the axis W_c [N]
P_INV_MC = 11  # 1 / m_c [1/kg]
NP = 12


@kernel(fastmath=FMA)
def current_rate(v: float, i: float, p: FloatArray) -> float:
    """(2) di/dt = (V_i - i R) / L [A/s]; v [V], i [A]."""
    return float((v - p[P_R] * i) / p[P_L])


@kernel(fastmath=FMA)
def magnetic_force(i: float, p: FloatArray) -> float:
    """(3) F_M = k_si i [N]."""
    return float(p[P_KSI] * i)


@kernel(fastmath=FMA)
def nozzle_force(pv: float, p: FloatArray) -> float:
    """(5) F_P = P_v A_sc [N]; pv [Pa, gauge]."""
    return float(pv * p[P_ASC])


@kernel(fastmath=FMA)
def seat_force(xc: float, vc: float, p: FloatArray) -> float:
    """(6) seat reaction [N], >= 0, on the core pressed below its seat (x_c <= 0)."""
    if xc > 0.0:
        return 0.0
    return float(max(0.0, -p[P_KSEAT] * xc - p[P_FSEAT] * vc))


@kernel(fastmath=FMA)
def core_force(i: float, xc: float, vc: float, pv: float, f_gap: float, p: FloatArray) -> float:
    """(4) net force on the core [N]; f_gap [N] is the valve's F_Gap (<= 0 in contact)."""
    return float(
        magnetic_force(i, p) + nozzle_force(pv, p) + seat_force(xc, vc, p) - p[P_WC]
        - p[P_KC] * (xc + p[P_XC0]) - p[P_FC] * vc - f_gap
    )


def pack_into(params: Params, p: FloatArray, gravity: float) -> None:
    """Write this module's entries of ``p`` (SI) from the YAML (engineering units there).

    ``gravity`` [m/s^2] is the component of g along the axes; ``P_XC0`` is left for the calibration.
    """
    p[P_R] = params.number("coil_resistance_ohm", minimum=1e-3)
    p[P_L] = 1e-3 * params.number("coil_inductance_mh", minimum=1e-3)
    p[P_KSI] = params.number("force_gain_n_per_a", minimum=1e-6)
    p[P_MC] = 1e-3 * params.number("core_mass_g", minimum=1e-3)
    p[P_KC] = 1e3 * params.number("core_spring_n_per_mm", minimum=1e-6)
    p[P_XC0] = math.nan
    p[P_FC] = params.number("core_damping_ns_per_m", minimum=0.0)
    p[P_ASC] = 0.25 * math.pi * (1e-3 * params.number("core_jet_diameter_mm", minimum=0.0)) ** 2
    p[P_KSEAT] = 1e3 * params.number("core_seat_stiffness_n_per_mm", minimum=0.0)
    p[P_FSEAT] = params.number("core_seat_damping_ns_per_m", minimum=0.0)
    p[P_WC] = p[P_MC] * gravity
    p[P_INV_MC] = 1.0 / p[P_MC]
