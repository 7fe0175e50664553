"""Mean-value gasoline engine of the FHEV: seed 000 section 2.1, eqs 1-5 (Hendricks' MVEM).

Three subsystems, as in the paper, plus the drag of the unfired engine (seed 002 eq 8)::

    (1) throttle      m_at = pi/4 c_t D^2 P_am sqrt(k') / sqrt(R T_am) b1(alpha) b2(P_m) + m_at0
                      k' = 2k/(k-1),  b1 = 1 - cos(alpha - alpha0),
                      b2 = sqrt(P_r^(2/k) - P_r^((k+1)/k)),  P_r = max(P_m/P_am, (2/(k+1))^(k/(k-1)))
    (2) intake valve  m_ap = n V_e (S_i P_m - y_i) / (120 R T_m)       (Hendricks: P_m eta_c = S_i P_m - y_i)
    (3) manifold      dP_m/dt = R T_m / V_m (m_at - m_ap)
    (4) fuel film     m_fv = (1 - x) m_fi,  dm_ff/dt = (x m_fi - m_ff) / tau_f,  m_f = m_fv + m_ff
    (5) crankshaft    T_i = H_u eta_i m_f(t - tau_d) / w,  eta_i = eta(n) eta(P_m) eta(lambda) eta(theta)
                      T_e = T_i - T_fric - T_pump,  I_e dw/dt = T_e - T_load   (speed_mode "free")

Units. The kernel works in SI (Pa, K, kg/s, rad/s, J/kg). Hendricks' y_i = 0.097 is in **bar**
(his P_m is in bar: with y_i in Pa the correction would be nil): the YAML keeps the printed
0.097 bar and ``pack`` stores 9.7 kPa. The efficiency polynomial in P_m also takes P_m in bar.
With S_i = 0.952 and y_i = 0.097 bar, eta_c = S_i - y_i/P_m is 0.855 at 1 bar and 0.71 at 0.4 bar;
below y_i/S_i = 0.102 bar no air enters the cylinders (m_ap is clamped at 0).

Choices the paper leaves open (each parameter's source in ``engine.yaml`` says "chosen: ..."):

- Choked flow: P_r is floored at the critical ratio 0.528 (k = 1.4) as in (1). Near P_r = 1 the
  square root has an infinite slope (a stiff, non-Lipschitz kernel at wide-open throttle and low
  speed); above ``throttle_pr_linear`` (0.99) b2 is continued linearly to 0 at P_r = 1, and the
  flow stops (no back-flow) for P_m >= P_am. ``m_at0`` (leak past the closed plate) is the leak
  in choked flow, scaled by b2 / b2_crit so that it too stops at P_m = P_am (a constant leak
  would pressurise a stopped engine's manifold above ambient).
- Fuelling (the ECU's injection, evaluated in the kernel): lambda feed-forward on the cylinder
  air flow, m_f,des = m_ap / (AFR_st lambda_target) while ``ignition`` >= 0.5, else 0; then the
  usual x-tau wall-wetting compensation with the ECU's own estimates x^, tau^ (state
  ``X_MFF_ECU``, the ECU's film estimate): m_fi = max(0, (m_f,des - m_ff^) / (1 - x^)),
  dm_ff^/dt = (x^ m_fi - m_ff^) / tau^. With x^ = 0 it is the plain feed-forward m_fi = m_f,des.
- Combustion delay tau_d = ``combustion_delay_rev`` x 60/n (induction to power stroke) as two
  cascaded first-order lags of tau_d/2 each (mean delay tau_d, no inverse response as a Pade has).
  What goes through the delay is the charge's "efficiency-weighted fuel" q = eta(P_m) eta(lambda)
  m_f formed at the intake valve; eta(n) and eta(theta) apply at firing: T_i = H_u eta(n) eta(theta)
  q(t - tau_d) / w. With ignition off T_i = 0 at once (spark cut), and no fuel is injected.
- Friction: seed 002 eq 8, FMEP [bar] = c0 + c1 N/1000 + c2 (N/1000)^2, T_fric = FMEP V_e/(4 pi).
  Pumping: T_pump = (P_exh - P_m) V_e / (4 pi), P_exh = P_am + dp_rated (m_ap / m_rated)^2. At
  standstill the drag is the breakaway friction (0.97 bar FMEP); the crankshaft does not turn
  backwards (free mode clamps w >= 0). ``drag_torque_nm`` = T_fric + T_pump >= 0.

Why the step response overshoots (section 2.2's "slight overshoot"): at an imposed speed the
air path (3) is first order and the delay is two real lags, so the cylinder air flow never
overshoots, and rich mixtures are air-limited (torque ~ air x eta(lambda)/lambda, at most +3.4 %
at lambda 0.88). The fuel does: the wall-wetting compensation is calibrated rich of the true
film (x^ = 0.38 > x = 0.22, tau^ = 0.35 s > tau = 0.25 s: tip-in enrichment, as ECUs are set to
avoid lean hesitation), so the port fuel leads the air and the cylinder lambda dips to ~0.89 (the
max-torque mixture) while the air charge approaches its final value; the torque overshoots by
~2.5 % and settles back as the compensator's excess decays. Without compensation (x^ = 0) the
film gives a lean dip (lambda up to 1.11) and a slow, monotonic approach (t95 0.43 s, not 0.28 s).

Discrete logic lives in :func:`post_step` (after each substep): pressure clamps, non-negative
film and lag states, w >= 0; in "imposed" mode the speed state is set to the ``speed_rpm`` input.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.errors import ConfigError
from rig.model import Params, Port

RPM = 60.0 / (2.0 * math.pi)  # r/min per rad/s

# inputs
U_THROTTLE_DEG = 0  # throttle plate angle alpha [deg], clamped to [alpha0, 90]
U_IGNITION = 1  # spark + fuel enabled, 0/1 (>= 0.5 is on)
U_SPEED_RPM = 2  # imposed crank speed [r/min] (speed_mode "imposed")
U_LOAD_TORQUE_NM = 3  # load torque on the crank [Nm] (speed_mode "free")
U_SPARK_DEG = 4  # spark advance theta [deg BTDC]
U_LAMBDA_TARGET = 5  # fuelling lambda target [-]
NU = 6

# states
X_PM = 0  # manifold pressure P_m [Pa]                                  (3)
X_MFF = 1  # fuel film mass flow m_ff [kg/s]                             (4)
X_QB1 = 2  # combustion delay, first lag of q = eta(P_m) eta(lambda) m_f [kg/s]   (5)
X_QB2 = 3  # combustion delay, second lag: q(t - tau_d) [kg/s]           (5)
X_OMEGA = 4  # crank speed w [rad/s]                                     (5)
X_MFF_ECU = 5  # the ECU's wall-wetting estimate m_ff^ [kg/s]
NX = 6

# outputs
Y_TORQUE_NM = 0  # effective torque T_e at the crank [Nm]: > 0 firing, < 0 drag
Y_INDICATED_TORQUE_NM = 1  # T_i [Nm]
Y_DRAG_TORQUE_NM = 2  # T_fric + T_pump [Nm], >= 0
Y_MAP_KPA = 3  # P_m [kPa]
Y_AIR_FLOW_GPS = 4  # m_ap into the cylinders [g/s]
Y_FUEL_FLOW_GPS = 5  # injected fuel m_fi [g/s]
Y_SPEED_RPM = 6  # crank speed [r/min]
Y_FRICTION_TORQUE_NM = 7  # T_fric [Nm]
Y_PUMPING_TORQUE_NM = 8  # T_pump [Nm]
Y_THROTTLE_AIR_FLOW_GPS = 9  # m_at [g/s]
Y_PORT_FUEL_FLOW_GPS = 10  # m_f into the cylinders [g/s]
Y_LAMBDA_CYL = 11  # cylinder lambda m_ap / (AFR m_f) [-] (99 with no fuel)
NY = 12

# packed parameters (SI)
P_PAM = 0  # ambient pressure [Pa]
P_TAM = 1  # ambient temperature [K]
P_TM = 2  # manifold temperature [K]
P_R = 3  # gas constant [J/(kg K)]
P_KAPPA = 4  # ratio of specific heats k [-]
P_THR_K = 5  # pi/4 c_t D^2 P_am sqrt(k') / sqrt(R T_am) [kg/s]
P_ALPHA0 = 6  # closed plate angle alpha0 [rad]
P_MAT0 = 7  # leak m_at0 in choked flow [kg/s]
P_PR_CRIT = 8  # critical pressure ratio (2/(k+1))^(k/(k-1)) [-]
P_B2_CRIT = 9  # b2 at the critical ratio [-]
P_PR_LIN = 10  # b2 linear above this P_r [-]
P_B2_LIN = 11  # b2 at P_PR_LIN [-]
P_VE = 12  # displacement V_e [m^3]
P_VM = 13  # manifold + port volume V_m [m^3]
P_SI = 14  # Hendricks S_i [-]
P_YI = 15  # Hendricks y_i [Pa]
P_X = 16  # fuel film fraction x [-]
P_TAUF = 17  # film evaporation time constant tau_f [s]
P_AFR = 18  # stoichiometric air/fuel ratio [-]
P_HU = 19  # lower heating value H_u [J/kg]
P_ETA_I0 = 20  # eta(n) = eta_i0 - eta_in exp(-n/n0)
P_ETA_IN = 21
P_N0 = 22  # [r/min]
P_PM0 = 23  # eta(P_m) = P_m0 + P_m1 P_m + P_m2 P_m^2, P_m in bar
P_PM1 = 24
P_PM2 = 25
P_A0 = 26  # eta(lambda, n) = a0 + a1 lambda + a2 lambda^2 + a3 n, n in r/min
P_A1 = 27
P_A2 = 28
P_A3 = 29
P_K0 = 30  # eta(theta, n) = k0 + k1 (theta - (k2 n + k3))^2, theta in deg, n in r/min
P_K1 = 31
P_K2 = 32
P_K3 = 33
P_TD_REV = 34  # combustion delay [crank revolutions]
P_TD_NMIN = 35  # speed floor of the delay's 60/n [r/min]
P_FMEP0 = 36  # seed 002 eq 8 [Pa], [Pa per krpm], [Pa per krpm^2]
P_FMEP1 = 37
P_FMEP2 = 38
P_DP_EXH = 39  # exhaust back-pressure at the rated flow [Pa]
P_M_EXH = 40  # rated exhaust flow [kg/s]
P_IE = 41  # crank inertia I_e [kg m^2]
P_FREE = 42  # 1 = speed_mode "free", 0 = "imposed"
P_XHAT = 43  # ECU wall-wetting estimate x^ [-]
P_TAUHAT = 44  # ECU wall-wetting estimate tau^ [s]
P_WMIN = 45  # speed floor of T_i = P / w [rad/s]
P_SUBSTEP = 46  # [s]
P_W0 = 47  # initial speed [rad/s]
NP = 48

_SPEED_MODES = {"imposed": 0.0, "free": 1.0}


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p`` (module constants ``P_*``), range-checked."""
    n = params.number
    mode = params["speed_mode"]
    if mode not in _SPEED_MODES:
        raise ConfigError(f'{params.origin}: parameter "speed_mode" must be "imposed" or "free", but got {mode!r}.')
    kappa = n("kappa", minimum=1.01, maximum=1.67)
    r_gas = n("gas_constant", minimum=100.0, maximum=1000.0)
    pam = 1e3 * n("ambient_pressure_kpa", minimum=50.0, maximum=120.0)
    tam = n("ambient_temperature_k", minimum=200.0, maximum=350.0)
    ct = n("throttle_discharge_coeff", minimum=0.01, maximum=1.0)
    d = 1e-3 * n("throttle_diameter_mm", minimum=5.0, maximum=150.0)
    pr_lin = n("throttle_pr_linear", minimum=0.9, maximum=0.9999)
    x = n("film_fraction_x", minimum=0.0, maximum=0.9)
    xhat = n("ecu_film_fraction_x", minimum=0.0, maximum=0.9)
    h = n("substep_s", minimum=1e-6, maximum=1e-2)
    tauf = n("film_time_constant_s", minimum=1e-3, maximum=10.0)
    tauhat = n("ecu_film_time_constant_s", minimum=1e-3, maximum=10.0)
    for key, tau in (("film_time_constant_s", tauf), ("ecu_film_time_constant_s", tauhat)):
        if tau < 5.0 * h:
            raise ConfigError(
                f'{params.origin}: expected parameter "{key}" greater than or equal to 5 substeps '
                f"({5.0 * h} s), but got {tau}."
            )
    pr_crit = (2.0 / (kappa + 1.0)) ** (kappa / (kappa - 1.0))

    def b2(pr: float) -> float:
        return math.sqrt(pr ** (2.0 / kappa) - pr ** ((kappa + 1.0) / kappa))

    p = np.zeros(NP)
    p[P_PAM] = pam
    p[P_TAM] = tam
    p[P_TM] = n("manifold_temperature_k", minimum=200.0, maximum=400.0)
    p[P_R] = r_gas
    p[P_KAPPA] = kappa
    p[P_THR_K] = (
        math.pi / 4.0 * ct * d * d * pam * math.sqrt(2.0 * kappa / (kappa - 1.0)) / math.sqrt(r_gas * tam)
    )  # (1)
    p[P_ALPHA0] = math.radians(n("throttle_closed_angle_deg", minimum=0.0, maximum=30.0))
    p[P_MAT0] = 1e-3 * n("throttle_leak_gps", minimum=0.0, maximum=10.0)
    p[P_PR_CRIT] = pr_crit
    p[P_B2_CRIT] = b2(pr_crit)
    p[P_PR_LIN] = pr_lin
    p[P_B2_LIN] = b2(pr_lin)
    p[P_VE] = 1e-3 * n("displacement_l", minimum=0.05, maximum=10.0)
    p[P_VM] = 1e-3 * n("manifold_volume_l", minimum=0.05, maximum=20.0)
    p[P_SI] = n("hendricks_s_i", minimum=0.5, maximum=1.5)
    p[P_YI] = 1e5 * n("hendricks_y_i_bar", minimum=0.0, maximum=0.5)  # bar -> Pa
    p[P_X] = x
    p[P_TAUF] = tauf
    p[P_AFR] = n("afr_stoich", minimum=5.0, maximum=20.0)
    p[P_HU] = 1e6 * n("lower_heating_value_mj_per_kg", minimum=10.0, maximum=60.0)
    p[P_ETA_I0] = n("eta_i0", minimum=0.05, maximum=0.6)
    p[P_ETA_IN] = n("eta_in", minimum=0.0, maximum=0.6)
    p[P_N0] = n("eta_n0_rpm", minimum=1.0, maximum=10000.0)
    p[P_PM0] = n("eta_pm0")
    p[P_PM1] = n("eta_pm1_per_bar")
    p[P_PM2] = n("eta_pm2_per_bar2")
    p[P_A0] = n("eta_lambda_a0")
    p[P_A1] = n("eta_lambda_a1")
    p[P_A2] = n("eta_lambda_a2")
    p[P_A3] = n("eta_lambda_a3_per_rpm")
    p[P_K0] = n("eta_spark_k0")
    p[P_K1] = n("eta_spark_k1_per_deg2", maximum=0.0)
    p[P_K2] = n("eta_spark_k2_deg_per_rpm")
    p[P_K3] = n("eta_spark_k3_deg")
    p[P_TD_REV] = n("combustion_delay_rev", minimum=0.0, maximum=4.0)
    p[P_TD_NMIN] = n("combustion_delay_min_speed_rpm", minimum=10.0, maximum=2000.0)
    p[P_FMEP0] = 1e5 * n("fmep_c0_bar", minimum=0.0, maximum=5.0)
    p[P_FMEP1] = 1e5 * n("fmep_c1_bar_per_krpm", minimum=0.0, maximum=5.0)
    p[P_FMEP2] = 1e5 * n("fmep_c2_bar_per_krpm2", minimum=0.0, maximum=5.0)
    p[P_DP_EXH] = 1e3 * n("exhaust_backpressure_rated_kpa", minimum=0.0, maximum=100.0)
    p[P_M_EXH] = 1e-3 * n("exhaust_rated_flow_gps", minimum=1.0, maximum=1000.0)
    p[P_IE] = n("crank_inertia_kgm2", minimum=1e-3, maximum=10.0)
    p[P_FREE] = _SPEED_MODES[mode]
    p[P_XHAT] = xhat
    p[P_TAUHAT] = tauhat
    p[P_WMIN] = n("torque_min_speed_rpm", minimum=1.0, maximum=1000.0) / RPM
    p[P_SUBSTEP] = h
    p[P_W0] = n("initial_speed_rpm", minimum=0.0, maximum=10000.0) / RPM
    return p


@kernel
def throttle_flow(alpha_deg: float, pm: float, p: Any) -> float:  # pragma: no cover - compiled
    """(1) air mass flow past the throttle plate m_at [kg/s] at plate angle [deg] and P_m [Pa]."""
    pr = pm / p[P_PAM]
    if pr >= 1.0:
        return 0.0  # no flow (and no back-flow) at or above ambient
    kappa = p[P_KAPPA]
    if pr > p[P_PR_LIN]:  # regularised near P_r = 1 (see module docstring)
        b2 = p[P_B2_LIN] * (1.0 - pr) / (1.0 - p[P_PR_LIN])
    else:
        pr = max(pr, p[P_PR_CRIT])  # choked below the critical ratio
        b2 = math.sqrt(max(pr ** (2.0 / kappa) - pr ** ((kappa + 1.0) / kappa), 0.0))
    a = math.radians(min(max(alpha_deg, 0.0), 90.0))
    b1 = 1.0 - math.cos(max(a - p[P_ALPHA0], 0.0))
    return float(p[P_THR_K] * b1 * b2 + p[P_MAT0] * b2 / p[P_B2_CRIT])


@kernel
def port_air_flow(pm: float, n_rpm: float, p: Any) -> float:  # pragma: no cover - compiled
    """(2) air mass flow into the cylinders m_ap [kg/s] (Hendricks: P_m eta_c = S_i P_m - y_i)."""
    return float(max(n_rpm * p[P_VE] * (p[P_SI] * pm - p[P_YI]) / (120.0 * p[P_R] * p[P_TM]), 0.0))


@kernel
def efficiency_charge(pm: float, lam: float, n_rpm: float, p: Any) -> float:  # pragma: no cover - compiled
    """eta(P_m) eta(lambda, n) of (5): the factors set by the charge at the intake valve [-]."""
    pb = pm * 1e-5
    e_p = p[P_PM0] + p[P_PM1] * pb + p[P_PM2] * pb * pb
    e_l = p[P_A0] + p[P_A1] * lam + p[P_A2] * lam * lam + p[P_A3] * n_rpm
    return float(max(e_p, 0.0) * max(e_l, 0.0))


@kernel
def efficiency_firing(n_rpm: float, theta_deg: float, p: Any) -> float:  # pragma: no cover - compiled
    """eta(n) eta(theta, n) of (5): the factors set at firing [-]."""
    e_n = p[P_ETA_I0] - p[P_ETA_IN] * math.exp(-n_rpm / p[P_N0])
    dth = theta_deg - (p[P_K2] * n_rpm + p[P_K3])
    e_t = p[P_K0] + p[P_K1] * dth * dth
    return float(max(e_n, 0.0) * max(e_t, 0.0))


@kernel
def drag_torques(n_rpm: float, pm: float, m_ap: float, p: Any) -> tuple[float, float]:  # pragma: no cover - compiled
    """(friction, pumping) torques [Nm]: seed 002 eq 8 FMEP and the manifold-to-exhaust pumping loop."""
    nk = n_rpm * 1e-3
    fmep = p[P_FMEP0] + p[P_FMEP1] * nk + p[P_FMEP2] * nk * nk
    r = m_ap / p[P_M_EXH]
    p_exh = p[P_PAM] + p[P_DP_EXH] * r * r
    k = p[P_VE] / (4.0 * math.pi)  # four-stroke: mep x V_e / (4 pi)
    return float(fmep * k), float(max(p_exh - pm, 0.0) * k)


@kernel
def speed_radps(x: Any, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """Crank speed w [rad/s]: the state in free mode, the input in imposed mode (>= 0)."""
    if p[P_FREE] > 0.5:
        return float(max(x[X_OMEGA], 0.0))
    return float(max(u[U_SPEED_RPM], 0.0) / RPM)


@kernel
def core(x: Any, u: Any, p: Any) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:  # pragma: no cover - compiled
    """All algebraic quantities at (x, u).

    Returns (w [rad/s], m_at, m_ap, m_fi, m_f [kg/s], lambda [-], q_in [kg/s], T_i, T_fric,
    T_pump, T_e [Nm]).
    """
    w = speed_radps(x, u, p)
    n_rpm = w * RPM
    pm = x[X_PM]
    m_at = throttle_flow(u[U_THROTTLE_DEG], pm, p)  # (1)
    m_ap = port_air_flow(pm, n_rpm, p)  # (2)
    on = u[U_IGNITION] >= 0.5
    if on:  # the ECU's injection: lambda feed-forward on m_ap + wall-wetting compensation
        lam_t = max(u[U_LAMBDA_TARGET], 0.3)
        m_des = m_ap / (p[P_AFR] * lam_t)
        m_fi = max((m_des - x[X_MFF_ECU]) / (1.0 - p[P_XHAT]), 0.0)
    else:
        m_fi = 0.0
    m_f = (1.0 - p[P_X]) * m_fi + max(x[X_MFF], 0.0)  # (4)
    lam = m_ap / (p[P_AFR] * m_f) if m_f > 1e-12 else 99.0
    q_in = efficiency_charge(pm, lam, n_rpm, p) * m_f if on else 0.0
    if on:
        t_i = p[P_HU] * efficiency_firing(n_rpm, u[U_SPARK_DEG], p) * max(x[X_QB2], 0.0) / max(w, p[P_WMIN])  # (5)
    else:
        t_i = 0.0  # spark cut
    t_f, t_p = drag_torques(n_rpm, pm, m_ap, p)
    return w, m_at, m_ap, m_fi, m_f, lam, q_in, t_i, t_f, t_p, t_i - t_f - t_p


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """dx/dt in place: (3) manifold, (4) film, (5) combustion delay and crankshaft, ECU film estimate."""
    w, m_at, m_ap, m_fi, _m_f, _lam, q_in, _t_i, _t_f, _t_p, t_e = core(x, u, p)
    dx[X_PM] = p[P_R] * p[P_TM] / p[P_VM] * (m_at - m_ap)  # (3)
    dx[X_MFF] = (p[P_X] * m_fi - x[X_MFF]) / p[P_TAUF]  # (4)
    half_td = 0.5 * p[P_TD_REV] * 60.0 / max(w * RPM, p[P_TD_NMIN])
    if half_td > 0.0:  # (5) m_f(t - tau_d): two lags of tau_d / 2
        dx[X_QB1] = (q_in - x[X_QB1]) / half_td
        dx[X_QB2] = (x[X_QB1] - x[X_QB2]) / half_td
    else:
        dx[X_QB1] = 0.0
        dx[X_QB2] = 0.0
    if p[P_FREE] > 0.5:  # (5) I_e dw/dt = T_e - T_load
        dw = (t_e - u[U_LOAD_TORQUE_NM]) / p[P_IE]
        dx[X_OMEGA] = 0.0 if (x[X_OMEGA] <= 0.0 and dw < 0.0) else dw
    else:
        dx[X_OMEGA] = 0.0
    dx[X_MFF_ECU] = (p[P_XHAT] * m_fi - x[X_MFF_ECU]) / p[P_TAUHAT]


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep: P_m within (0, P_am], film and lag states >= 0, w >= 0 (imposed: w = input)."""
    x[X_PM] = min(max(x[X_PM], 1.0), p[P_PAM])
    x[X_MFF] = max(x[X_MFF], 0.0)
    x[X_QB1] = max(x[X_QB1], 0.0)
    x[X_QB2] = max(x[X_QB2], 0.0)
    x[X_MFF_ECU] = max(x[X_MFF_ECU], 0.0)
    if p[P_FREE] > 0.5:
        x[X_OMEGA] = max(x[X_OMEGA], 0.0)
    else:
        x[X_OMEGA] = max(u[U_SPEED_RPM], 0.0) / RPM
    if p[P_TD_REV] <= 0.0:  # no delay: the lag states follow the charge at once
        q_in = core(x, u, p)[6]
        x[X_QB1] = q_in
        x[X_QB2] = q_in


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs ``Y_*`` in place (units in their names)."""
    w, m_at, m_ap, m_fi, m_f, lam, _q, t_i, t_f, t_p, t_e = core(x, u, p)
    y[Y_TORQUE_NM] = t_e
    y[Y_INDICATED_TORQUE_NM] = t_i
    y[Y_DRAG_TORQUE_NM] = t_f + t_p
    y[Y_MAP_KPA] = x[X_PM] * 1e-3
    y[Y_AIR_FLOW_GPS] = m_ap * 1e3
    y[Y_FUEL_FLOW_GPS] = m_fi * 1e3
    y[Y_SPEED_RPM] = w * RPM
    y[Y_FRICTION_TORQUE_NM] = t_f
    y[Y_PUMPING_TORQUE_NM] = t_p
    y[Y_THROTTLE_AIR_FLOW_GPS] = m_at * 1e3
    y[Y_PORT_FUEL_FLOW_GPS] = m_f * 1e3
    y[Y_LAMBDA_CYL] = lam


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: engine at rest or at ``initial_speed_rpm`` unfired, manifold at ambient, no fuel."""
    x = np.zeros(NX)
    x[X_PM] = p[P_PAM]
    x[X_OMEGA] = p[P_W0]
    return x


@kernel
def advance(t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any) -> float:  # pragma: no cover - compiled
    """``post_step`` (applies the imposed speed at once), then n x (ODE3 substep + post_step).

    ``w`` is a :func:`plant_models.integrators.workspace` ``(5, NX)``; the substeps are
    :data:`plant_models.integrators.ode3_substeps` (the ODE3 of ``ode3_advance``, inlined).
    """
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


STATE_NAMES = ("map_pa", "film_flow_kgps", "delay_lag1_kgps", "delay_lag2_kgps", "speed_radps", "ecu_film_kgps")


class Engine(CompiledModel):
    """Mean-value engine of seed 000 eqs 1-5; see the module docstring."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "throttle_deg": Port("deg", 0.0, "throttle plate angle alpha, 0..90 (clamped)"),
        "ignition": Port("-", 0.0, "1 = spark and fuel enabled, 0 = unfired (cranking / fuel cut)"),
        "speed_rpm": Port("r/min", 0.0, "crank speed, used when speed_mode is imposed (coupled: the driveline's)"),
        "load_torque_nm": Port("Nm", 0.0, "load torque on the crankshaft, used when speed_mode is free"),
        "spark_advance_deg": Port("deg", 25.0, "spark advance BTDC (default: spark_advance_default_deg)"),
        "lambda_target": Port("-", 1.0, "fuelling air/fuel ratio relative to stoichiometric"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "torque_nm": Port("Nm", 0.0, "effective torque at the crank T_e: > 0 firing, < 0 (drag) unfired"),
        "indicated_torque_nm": Port("Nm", 0.0, "indicated torque T_i (eq 5)"),
        "drag_torque_nm": Port("Nm", 0.0, "friction (seed 002 eq 8) + pumping torque, >= 0; breakaway level at rest"),
        "map_kpa": Port("kPa", 0.0, "manifold pressure P_m"),
        "air_flow_gps": Port("g/s", 0.0, "air mass flow into the cylinders m_ap (eq 2)"),
        "fuel_flow_gps": Port("g/s", 0.0, "injected fuel mass flow m_fi"),
        "speed_rpm": Port("r/min", 0.0, "crank speed"),
        "friction_torque_nm": Port("Nm", 0.0, "friction torque FMEP V_e / (4 pi)"),
        "pumping_torque_nm": Port("Nm", 0.0, "pumping torque (P_exh - P_m) V_e / (4 pi)"),
        "throttle_air_flow_gps": Port("g/s", 0.0, "air mass flow past the throttle m_at (eq 1)"),
        "port_fuel_flow_gps": Port("g/s", 0.0, "cylinder port fuel flow m_f = m_fv + m_ff (eq 4)"),
        "lambda_cyl": Port("-", 0.0, "cylinder air/fuel ratio relative to stoichiometric (99: no fuel)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("engine.yaml")
    INPUT_ORDER = ("throttle_deg", "ignition", "speed_rpm", "load_torque_nm", "spark_advance_deg", "lambda_target")
    OUTPUT_ORDER = tuple(OUTPUTS)

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    POST_STEP_ON_RESET = True
    STATE_NAMES: ClassVar[tuple[str, ...]] = STATE_NAMES

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        self.spark_default_deg = params.number("spark_advance_default_deg", minimum=-30.0, maximum=60.0)
        p = pack(params)
        return p, float(p[P_SUBSTEP])

    def param_defaults(self, params: Params) -> dict[str, float]:
        return {"spark_advance_deg": self.spark_default_deg}
