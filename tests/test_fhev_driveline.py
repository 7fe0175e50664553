"""FHEV main clutch and driveline (seed 000 eqs 14-15; seed 001 eqs 87-100), in simulated time.

Seed 000 prints no figure of the driveline alone (its Fig. 11 is the closed-loop engine start, held
in the VCU test), so these tests hold the model to its equations and to physics: energy balance,
the slip/lock/slip sequence against the locked-clutch torque of eq 93, cranking an engine at rest,
the steady speed against the road-load balance of eqs 94-99, and the jerk filter's step response.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import pytest
from numba import njit

from plant_models.fhev import driveline as dl
from plant_models.fhev.driveline import Driveline
from plant_models.integrators import ode3_advance, workspace
from rig.errors import ConfigError

Schedule = Callable[[float, Driveline], None]
COLUMNS = ("t", *Driveline.OUTPUTS, "ke")


def run(m: Driveline, schedule: Schedule, t_end: float, dt: float) -> dict[str, np.ndarray]:
    """Step the model; record the outputs at every step end plus the inputs held over each step."""
    n = round(t_end / dt)
    rows = np.zeros((n + 1, len(COLUMNS)))
    held = np.zeros((n, len(Driveline.INPUTS)))
    rows[0] = [0.0, *m.outputs.values(), m.kinetic_energy_j()]
    for k in range(n):
        t = k * dt
        schedule(t, m)
        held[k] = list(m.inputs.values())
        m.step(t, dt)
        rows[k + 1] = [t + dt, *m.outputs.values(), m.kinetic_energy_j()]
    rec = {c: rows[:, j] for j, c in enumerate(COLUMNS)}
    rec.update({f"in_{c}": held[:, j] for j, c in enumerate(Driveline.INPUTS)})
    return rec


def rad(rpm: np.ndarray) -> np.ndarray:
    return rpm / dl.RPM


def locked_torque(m: Driveline, te: float, tm: float, v_kmh: float, gear: int) -> float:
    """Eq 93 generalised, written out here independently: T_req = T_e - I_e dw with dw from (15).

    Road loads from eqs 95-96 at v (grade 0, no brake); power to the wheels, so eta = eta_t.
    """
    q = m.params
    i = q["dct_ratios"][gear - 1] * q["final_drive_ratio"]
    eta = q["transmission_efficiency"]
    mass, rw = q["vehicle_mass_kg"], q["wheel_radius_m"]
    v = v_kmh / 3.6
    f = 0.5 * q["air_density_kgm3"] * q["drag_coefficient"] * q["frontal_area_m2"] * v * v
    f += mass * q["gravity_mps2"] * (q["rolling_coeff_0"] + q["rolling_coeff_1"] * v * v)
    iw = q["wheel_rot_inertia_kgm2"] + mass * rw * rw
    ie, im = q["engine_inertia_kgm2"], q["isg_inertia_kgm2"]
    dw = (te + tm - f * rw / (i * eta)) / (ie + im + iw / (i * i * eta))
    return float(te - ie * dw)


# --- energy -----------------------------------------------------------------------------------


def test_energy_balance_with_losses_off() -> None:
    """Engine + ISG work = kinetic energy change + clutch dissipation, within 0.1 %.

    Losses off (eta_t = 1, no aero/rolling), no brake, no grade. The sequence slips, locks, is
    torn open by an engine torque step, slips and re-locks. The balance is computed here from the
    sampled outputs (trapezoidal speeds x held torques, dt = 1 ms) and the kinetic energy; the
    margin 0.1 % is the requirement. The model's own bookkeeping states must close to 1e-6.
    """
    m = Driveline({"losses_enabled": 0, "initial_vehicle_speed_kmh": 20.0, "initial_gear": 2,
                   "initial_engine_speed_rpm": 2500.0})

    def schedule(t: float, m: Driveline) -> None:
        m.inputs["gear"] = 2
        m.inputs["isg_torque_nm"] = 30.0
        m.inputs["engine_torque_nm"] = 50.0 if t < 1.5 else (200.0 if t < 2.2 else -20.0)
        m.inputs["clutch_force_n"] = min(2000.0, 4000.0 * t)

    x0 = m.x.copy()
    dt = 1e-3
    r = run(m, schedule, 3.5, dt)
    s = m.states()
    assert s["lock_events"] == 2 and s["unlock_events"] == 1  # slip -> lock -> slip -> lock
    we, wm = rad(r["engine_speed_rpm"]), rad(r["isg_speed_rpm"])

    def mid(a: np.ndarray) -> np.ndarray:
        return np.asarray(0.5 * (a[1:] + a[:-1]))

    w_in = float(np.sum(r["in_engine_torque_nm"] * mid(we) + r["in_isg_torque_nm"] * mid(wm)) * dt)
    slip = we - wm
    e_clutch = float(np.sum(r["clutch_torque_nm"][1:] * mid(slip)) * dt)
    dke = r["ke"][-1] - r["ke"][0]
    err = (w_in - dke - e_clutch) / w_in
    print(f"W_in {w_in:.1f} J, dKE {dke:.1f} J, clutch {e_clutch:.1f} J: error {100 * err:.2e} % (margin 0.1 %)")
    assert abs(err) < 1e-3
    # the model's bookkeeping: the same balance, exactly up to the integration error
    w_model = s["engine_work_j"] + s["isg_work_j"]
    closure = w_model - dke - s["clutch_loss_j"] - s["driveline_loss_j"] - s["road_work_j"]
    assert abs(s["driveline_loss_j"]) < 1e-9 * w_model and s["road_work_j"] == 0.0
    assert abs(closure) < 1e-6 * w_model, closure
    assert s["clutch_loss_j"] == pytest.approx(e_clutch, rel=1e-3)
    assert x0[dl.X_W_ENGINE] == 0.0


def test_bookkeeping_closes_with_losses_on_and_regen() -> None:
    """With eta_t, road loads, a grade, braking and regenerative ISG torque the balance still closes,
    and the transmission loss is never negative (eta^sgn(power), seed 001 eq 84)."""
    m = Driveline({"initial_vehicle_speed_kmh": 60.0, "initial_gear": 4})

    def schedule(t: float, m: Driveline) -> None:
        m.inputs.update(gear=4 if t < 3.0 else 3, grade_pct=4.0,
                        isg_torque_nm=80.0 if t < 2.0 else -60.0,
                        brake_torque_nm=0.0 if t < 4.0 else 800.0)

    r = run(m, schedule, 6.0, 1e-2)
    s = m.states()
    closure = s["engine_work_j"] + s["isg_work_j"] - (r["ke"][-1] - r["ke"][0]) - s["clutch_loss_j"] \
        - s["driveline_loss_j"] - s["road_work_j"]
    assert abs(closure) < 1e-6 * abs(s["isg_work_j"])
    assert s["driveline_loss_j"] > 0.0
    assert np.all(np.diff(r["vehicle_speed_kmh"][r["t"] > 4.05]) < 0.0)  # braking


# --- slip / lock / slip -----------------------------------------------------------------------


def test_slip_lock_slip_at_static_capacity_without_chatter() -> None:
    """Ramp the clutch force up (engine faster than the ISG), hold, ramp it down.

    The clutch locks once, when the slip crosses zero and T_req <= T_cs; it unlocks once, at the
    substep where T_req (eq 93, checked against an independent evaluation) exceeds T_cs. Sampled
    at the 0.1 ms substep; margin at unlock: T_cs falls 149 Nm/s x 1e-4 s = 0.015 Nm per substep,
    so 0.05 Nm. Momentum at locking: I_e w_e + J_2 w_m changes by the external impulse of one
    substep only (<= 1e-3 relative).
    """
    gear = 2
    m = Driveline({"initial_vehicle_speed_kmh": 30.0, "initial_gear": gear, "initial_engine_speed_rpm": 2500.0})
    te, tm = 40.0, 20.0

    def schedule(t: float, m: Driveline) -> None:
        m.inputs.update(gear=gear, engine_torque_nm=te, isg_torque_nm=tm)
        m.inputs["clutch_force_n"] = 5000.0 * t if t < 0.6 else (3000.0 if t < 1.5 else max(0.0, 3000.0 - 2000.0 * (t - 1.5)))

    dt = m.h
    r = run(m, schedule, 3.5, dt)
    lk = r["clutch_locked"]
    edges = np.flatnonzero(np.diff(lk))
    assert m.states()["lock_events"] == 1 and m.states()["unlock_events"] == 1  # no hidden toggles
    assert len(edges) == 2 and lk[edges[0] + 1] == 1.0 and lk[edges[1] + 1] == 0.0
    k_lock, k_unlock = edges[0] + 1, edges[1] + 1
    # locking: slip had just crossed zero (it was above the threshold one substep earlier)
    slip_before = r["slip_rpm"][k_lock - 1] / dl.RPM
    assert 0.0 < slip_before < 1.0
    t_req_lock = r["clutch_torque_nm"][k_lock]
    assert abs(t_req_lock) <= r["clutch_capacity_nm"][k_lock]
    assert t_req_lock == pytest.approx(locked_torque(m, te, tm, r["vehicle_speed_kmh"][k_lock], gear), rel=1e-6)
    # momentum across the locking substep
    q = m.params
    i = q["dct_ratios"][gear - 1] * q["final_drive_ratio"]
    ie = q["engine_inertia_kgm2"]
    j2 = q["isg_inertia_kgm2"] + (q["wheel_rot_inertia_kgm2"] + q["vehicle_mass_kg"] * q["wheel_radius_m"] ** 2) / i**2
    mom = ie * rad(r["engine_speed_rpm"]) + j2 * rad(r["isg_speed_rpm"])
    step_change = abs(mom[k_lock] - mom[k_lock - 1]) / mom[k_lock]
    usual = abs(mom[k_lock + 2] - mom[k_lock + 1]) / mom[k_lock]
    assert step_change < 1e-3 and step_change < 3.0 * usual + 1e-9
    # unlocking: the last locked substep carries T_req just below T_cs, the next is above it
    t_req_last = r["clutch_torque_nm"][k_unlock - 1]
    t_cs_last = r["clutch_capacity_nm"][k_unlock - 1]
    print(f"lock at {r['t'][k_lock]:.4f} s: T_req {t_req_lock:.3f} Nm, T_cs {r['clutch_capacity_nm'][k_lock]:.3f} Nm; "
          f"unlock at {r['t'][k_unlock]:.4f} s: last locked T_req {t_req_last:.4f} Nm vs T_cs {t_cs_last:.4f} Nm")
    assert 0.0 <= t_cs_last - t_req_last < 0.05
    t_req_unlock = locked_torque(m, te, tm, r["vehicle_speed_kmh"][k_unlock - 1], gear)
    assert t_req_unlock == pytest.approx(t_req_last, rel=1e-6)
    assert t_req_unlock > r["clutch_capacity_nm"][k_unlock]
    # after unlocking it slips at the dynamic torque, engine ahead, and the slip grows
    mu_ratio = q["mu_dynamic"] / q["mu_static"]
    assert r["clutch_torque_nm"][k_unlock] == pytest.approx(mu_ratio * r["clutch_capacity_nm"][k_unlock], rel=1e-9)
    assert np.all(np.diff(r["slip_rpm"][k_unlock:]) > 0.0)


def test_locking_post_step_conserves_momentum_exactly() -> None:
    """The merge at locking: I_e w_e + J_2 w_m unchanged, the kinetic energy lost is
    (1/2) I_e J_2 / (I_e + J_2) slip^2 and goes to the clutch dissipation."""
    m = Driveline({"initial_vehicle_speed_kmh": 40.0, "initial_gear": 3})
    p = m.p
    x = m.x.copy()
    x[dl.X_ENGINE_SPEED] = x[dl.X_ISG_SPEED] + 0.08  # slip below lock_slip_radps, still falling
    x[dl.X_SLIP_DIR] = 1.0
    u = np.zeros(dl.NU)
    u[dl.U_GEAR] = 3
    u[dl.U_CLUTCH_FORCE_N] = 2000.0
    i = dl.overall_ratio(p, 3)
    j2 = p[dl.P_IM] + p[dl.P_IW] / i**2
    ie = p[dl.P_IE]
    mom0 = ie * x[dl.X_ENGINE_SPEED] + j2 * x[dl.X_ISG_SPEED]
    ke0 = dl.kinetic_energy(x, p)
    dl.post_step(0.0, x, u, p)
    assert x[dl.X_LOCKED] == 1.0
    assert x[dl.X_ENGINE_SPEED] == x[dl.X_ISG_SPEED] == pytest.approx(i * x[dl.X_WHEEL_SPEED], rel=1e-15)
    assert ie * x[dl.X_ENGINE_SPEED] + j2 * x[dl.X_ISG_SPEED] == pytest.approx(mom0, rel=1e-14)
    loss = 0.5 * ie * j2 / (ie + j2) * 0.08**2
    assert ke0 - dl.kinetic_energy(x, p) == pytest.approx(loss, rel=1e-6)
    assert x[dl.X_E_CLUTCH] == pytest.approx(loss, rel=1e-6)


def test_gear_engagement_synchronises_conserving_momentum() -> None:
    """Engaging a gear while coasting in neutral: I_w w_w + i I_m w_m conserved, ISG tied to wheels."""
    m = Driveline({"initial_vehicle_speed_kmh": 50.0, "initial_isg_speed_rpm": 1000.0})
    p, x = m.p, m.x
    i = dl.overall_ratio(p, 3)
    mom0 = p[dl.P_IW] * x[dl.X_WHEEL_SPEED] + i * p[dl.P_IM] * x[dl.X_ISG_SPEED]
    m.inputs["gear"] = 3
    m.step(0.0, 1e-4)
    assert x[dl.X_GEAR] == 3.0
    assert x[dl.X_ISG_SPEED] == pytest.approx(i * x[dl.X_WHEEL_SPEED], rel=1e-12)
    mom1 = p[dl.P_IW] * x[dl.X_WHEEL_SPEED] + i * p[dl.P_IM] * x[dl.X_ISG_SPEED]
    assert mom1 == pytest.approx(mom0, rel=1e-5)  # one substep of road load in between
    assert x[dl.X_E_DRIVELINE] > 0.0


# --- cranking -----------------------------------------------------------------------------------


def test_engine_cranking_in_electric_drive() -> None:
    """Seed 000 6.1: the engine at rest stays at rest while the clutch torque is below its drag
    torque, then the closing clutch drags it up to the ISG speed while the ISG holds the vehicle
    (ISG torque = road-load torque + the clutch torque it loses, as the VCU's eq 17 does).
    Margins: breakaway within one 1 ms step of the force ramp (0.1 Nm); vehicle speed within 1 %.
    """
    gear = 2
    m = Driveline({"initial_vehicle_speed_kmh": 30.0, "initial_gear": gear})
    drag0, drag1 = 12.0, 0.02  # engine drag torque at rest [Nm] and per rad/s

    v0 = m.outputs["vehicle_speed_kmh"]
    q = m.params
    i = q["dct_ratios"][gear - 1] * q["final_drive_ratio"]
    t_hold = m.outputs["road_load_n"] * q["wheel_radius_m"] / (i * q["transmission_efficiency"])

    def schedule(t: float, m: Driveline) -> None:
        we = m.outputs["engine_speed_rpm"] / dl.RPM
        m.inputs["gear"] = gear
        m.inputs["engine_torque_nm"] = -(drag0 + drag1 * we)
        m.inputs["clutch_force_n"] = 0.0 if t < 0.2 else min(1500.0, 3000.0 * (t - 0.2))
        m.inputs["isg_torque_nm"] = t_hold - m.outputs["clutch_torque_nm"]

    r = run(m, schedule, 1.5, 1e-3)
    we = r["engine_speed_rpm"]
    assert np.all(we >= 0.0)  # the crankshaft is never driven backwards
    moving = np.flatnonzero(we > 0.0)[0]
    tc_start = -r["clutch_torque_nm"][moving]
    kd = m.p[dl.P_KD]
    print(f"engine breaks away at {r['t'][moving]:.3f} s with |T_c| {tc_start:.2f} Nm (drag {drag0} Nm)")
    assert we[moving - 1] == 0.0
    assert drag0 <= tc_start <= drag0 + 3000.0 * 1e-3 * kd + 1e-9
    k_lock = np.flatnonzero(r["clutch_locked"] > 0.5)[0]
    print(f"locked at {r['t'][k_lock]:.3f} s at {r['isg_speed_rpm'][k_lock]:.0f} r/min")
    assert r["t"][k_lock] < 1.2
    assert np.all(r["clutch_locked"][k_lock:] == 1.0)
    assert np.all(r["slip_rpm"][k_lock:] == 0.0)
    assert r["engine_speed_rpm"][-1] == pytest.approx(r["isg_speed_rpm"][-1])
    assert np.max(np.abs(r["vehicle_speed_kmh"] - v0)) < 0.01 * v0


# --- steady speed -------------------------------------------------------------------------------


def test_steady_speed_balances_road_loads() -> None:
    """Constant ISG torque in 6th gear from rest: the vehicle settles where
    T_m i eta / r_w = 1/2 rho C_d A v^2 + m g (C_r0 + C_r1 v^2)   (eqs 94-99, grade 0).
    Margin 0.1 % after 600 s (the linearised time constant is ~65 s). The balance does not depend on
    the substep, so this run uses 1 ms substeps (0.6 M instead of 6 M) to stay fast."""
    gear, tm = 6, 60.0
    m = Driveline({"substep_s": 1e-3})
    q = m.params
    i = q["dct_ratios"][gear - 1] * q["final_drive_ratio"]
    mg = q["vehicle_mass_kg"] * q["gravity_mps2"]
    f_drive = tm * i * q["transmission_efficiency"] / q["wheel_radius_m"]
    aero = 0.5 * q["air_density_kgm3"] * q["drag_coefficient"] * q["frontal_area_m2"]
    v_ss = math.sqrt((f_drive - mg * q["rolling_coeff_0"]) / (aero + mg * q["rolling_coeff_1"]))
    m.inputs.update(gear=gear, isg_torque_nm=tm)
    for k in range(600):
        m.step(float(k), 1.0)
    v = m.outputs["vehicle_speed_kmh"] / 3.6
    print(f"steady speed: model {3.6 * v:.3f} km/h, road-load balance {3.6 * v_ss:.3f} km/h")
    assert v == pytest.approx(v_ss, rel=1e-3)
    assert m.outputs["road_load_n"] == pytest.approx(f_drive, rel=2e-3)
    assert m.outputs["wheel_torque_nm"] == pytest.approx(f_drive * q["wheel_radius_m"], rel=1e-3)
    assert abs(m.outputs["acceleration_mps2"]) < 1e-3


def test_brake_holds_vehicle_on_grade() -> None:
    """At rest on a 10 % grade with 3000 Nm of brake: held, creeping at most w_min T_grade / T_b."""
    m = Driveline()
    m.inputs.update(brake_torque_nm=3000.0, grade_pct=10.0)
    for k in range(500):
        m.step(k * 1e-2, 1e-2)
    q = m.params
    t_grade = math.sin(math.atan(0.1)) * q["vehicle_mass_kg"] * q["gravity_mps2"] * q["wheel_radius_m"]
    bound = q["standstill_speed_radps"] * t_grade / 3000.0 * q["wheel_radius_m"] * 3.6
    assert -1.01 * bound < m.outputs["vehicle_speed_kmh"] < 0.0


# --- jerk ---------------------------------------------------------------------------------------


def test_jerk_is_filtered_derivative_of_acceleration() -> None:
    """A brake step while coasting in neutral: acceleration steps by -T_b r_w / I_w; the jerk of
    the 2nd-order Butterworth derivative peaks at w_j e^(-pi/4) x the step (0.456 w_j) at
    t = pi / (4 w_d). Margin 1 % (sampling at 1 ms of a 10 Hz filter)."""
    m = Driveline({"initial_vehicle_speed_kmh": 50.0, "losses_enabled": 0})
    m.inputs["brake_torque_nm"] = 1000.0
    r = run(m, lambda t, m: None, 0.3, 1e-3)
    da = r["acceleration_mps2"][1] - r["acceleration_mps2"][0]
    q = m.params
    iw = q["wheel_rot_inertia_kgm2"] + q["vehicle_mass_kg"] * q["wheel_radius_m"] ** 2
    assert da == pytest.approx(-1000.0 * q["wheel_radius_m"] / iw, rel=1e-9)
    wj = 2 * math.pi * q["jerk_filter_hz"]
    peak = wj * math.exp(-math.pi / 4) * da
    k = int(np.argmin(r["jerk_mps3"]))
    print(f"jerk peak {r['jerk_mps3'][k]:.3f} m/s^3 at {r['t'][k] * 1e3:.1f} ms, expected {peak:.3f}")
    assert r["jerk_mps3"][k] == pytest.approx(peak, rel=0.01)
    assert r["t"][k] == pytest.approx(math.pi / (4 * wj * math.sqrt(1 - 0.7071**2)), abs=1.5e-3)
    assert abs(r["jerk_mps3"][-1]) < 0.02 * abs(peak)


# --- implementation ------------------------------------------------------------------------------


def test_advance_is_ode3_plus_post_step() -> None:
    """The compiled loop is ode3_advance's Bogacki-Shampine step + post_step, bit for bit.

    ode3_advance is recompiled here without its on-disk cache: cached specialisations on a kernel
    argument end up in the shared cache index, where numba 0.68 fails to reload them
    ("underlying object has vanished")."""
    ode3 = njit(ode3_advance.py_func)
    m = Driveline({"initial_vehicle_speed_kmh": 30.0, "initial_gear": 2, "initial_engine_speed_rpm": 2000.0})
    u = np.array([60.0, 25.0, 800.0, 2.0, 0.0, 3.0])
    x1, x2 = m.x.copy(), m.x.copy()
    h = m.h
    dl.advance(0.0, x1, u, m.p, h, 50, workspace(dl.NX))
    w = workspace(dl.NX)
    dl.post_step(0.0, x2, u, m.p)
    t = 0.0
    for _ in range(50):
        t = ode3(dl.rhs, t, x2, u, m.p, h, 1, w)
        dl.post_step(t, x2, u, m.p)
    assert np.array_equal(x1, x2)


def test_inputs_clamped_and_unknown_gear_is_neutral() -> None:
    m = Driveline({"initial_vehicle_speed_kmh": 30.0, "initial_gear": 2})
    m.inputs.update(gear=9, clutch_force_n=-500.0)
    m.step(0.0, 1e-3)
    assert m.x[dl.X_GEAR] == 0.0
    assert m.outputs["clutch_capacity_nm"] == 0.0
    m.inputs["gear"] = float("nan")
    with pytest.raises(ValueError, match='input "gear" must be finite'):
        m.step(1e-3, 1e-3)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"mu_static": 0.1}, r'driveline.yaml: expected parameter "mu_static" greater than or equal to 0.11, but got 0.1.'),
        ({"clutch_inner_radius_m": 0.09}, r'"clutch_inner_radius_m" less than or equal to 0.08, but got 0.09'),
        ({"dct_ratios": [3.0, -1.0]}, r'"dct_ratios" gear 2 greater than 0, but got -1.0'),
        ({"losses_enabled": 2}, r'"losses_enabled" must be 0 or 1, but got 2'),
        ({"initial_gear": 8}, r'"initial_gear" less than or equal to 7.0, but got 8'),
    ],
)
def test_bad_parameters_one_line_errors(override: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)) as exc:
        Driveline(override)
    assert "\n" not in str(exc.value)
