"""The tractor VCU against the powertrain plant over CAN: the three simulations of seed 004 sec. 4 (the
30 -> 60 km/h step, the grade effect of fig. 4.6, a charge-sustaining drive cycle with every mode and the
low-SOC engine start), each from its config in virtual time through rig.loop.Rig (one run per fixture).

configs/tractor.yaml in virtual time (20 s, the driver profile 30 km/h, then 60 km/h at 10 s, the
2200 kg of Table II). The thesis (sec. 4 a, "at Kp = 2.2 and Ki = 0.008"): rise time 3.12 s,
settling time 3.6 s, steady-state error 0.022. Margin: the issue's +-20 % on each (the thesis prints
neither its definitions nor its plant's driveline data; ours are the rig's plant and the VCU's own
calibration, controllers/tractor/vcu.yaml).

How each is measured here, on ``RIG_TractorVehicle.Veh_GroundSpeed`` as the VCU receives it:

- final value ``v_f``: the mean speed over the last second, 19-20 s (9-10 s after the step);
- steady-state error: ``(v_d - v_f) / v_d`` with ``v_d`` = 60 km/h (the P offset the small Ki leaves:
  its integral time Kp/Ki = 275 s is far longer than the run);
- rise time: from 10 % to 90 % of the change ``v_f - v_0``, ``v_0`` the speed at the step (10 s);
- settling time: from the step to the last time the speed is outside +-2 % of ``v_f``.

The ICE speed PI over CAN (issue 14, defect: with the thesis' Kp 0.02 / Ki 0.01 read as throttle
fraction per r/min it limit-cycled 0 <-> 72 % every 60 ms at 10-14 s and 1-2 s): the throttle as the
VCU sends it (``vcu.ice_throttle_pct``), its total variation (the sum of |changes| per 10 ms frame, in
%) in the launch (1-2 s) and the step (10-14 s) and its peak-to-peak at steady 60 km/h (16-20 s:
15-16 s holds the Cruise entry, where the generator's load raises the throttle from ~20 to ~43 %).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from controllers.tractor.modes import ACCELERATE, CRUISE, START
from controllers.tractor.vcu import SYNCHRO_GENERATOR
from rig.clock import VirtualClock
from rig.config import parse_config
from rig.loop import Rig, RunResult
from rig.sinks import MemorySink

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "tractor.yaml"
GRADE_CONFIG = ROOT / "configs" / "tractor_grade.yaml"
CYCLE_CONFIG = ROOT / "configs" / "tractor_drive_cycle.yaml"

THESIS_RISE_S = 3.12  # seed 004 sec. 4 a
THESIS_SETTLING_S = 3.6
THESIS_STEADY_STATE_ERROR = 0.022
MARGIN = 0.20  # the issue's +-20 %
STEP_AT_S = 10.0  # the driver profile's step in configs/tractor.yaml
DEMAND_KMH = 60.0


@dataclass(frozen=True)
class StepResponse:
    """The step as measured (see the module docstring). Units: km/h, s."""

    v0_kmh: float
    final_kmh: float
    rise_s: float
    settling_s: float
    steady_state_error: float


def measure(speed: list[tuple[float, float]], duration_s: float) -> StepResponse:
    """The step response of (t [s], speed [km/h]) samples."""
    v0 = min(speed, key=lambda p: abs(p[0] - STEP_AT_S))[1]
    post = [(t, v) for t, v in speed if t >= STEP_AT_S]
    tail = [v for t, v in post if t >= duration_s - 1.0]
    vf = sum(tail) / len(tail)
    lo, hi = v0 + 0.1 * (vf - v0), v0 + 0.9 * (vf - v0)
    t10 = next(t for t, v in post if v >= lo)
    t90 = next(t for t, v in post if v >= hi)
    last_out = max((t for t, v in post if abs(v - vf) > 0.02 * vf), default=STEP_AT_S)
    return StepResponse(v0, vf, t90 - t10, last_out - STEP_AT_S, (DEMAND_KMH - vf) / DEMAND_KMH)


# the ICE loop's bounds; the head before the fix (x 1 per r/min) measured: total variation 1578 % (1-2 s),
# 8205 % (10-14 s), 279 % (15-20 s), peak-to-peak 10.3 % (16-20 s); after (x 0.3): 157, 123, 79 %; 4.5 %
THROTTLE_TV_LAUNCH_MAX_PCT = 400.0  # 1-2 s
THROTTLE_TV_STEP_MAX_PCT = 400.0  # 10-14 s: the step needs ~0 -> 100 -> 40 %, a few hundred at most
THROTTLE_TV_STEADY_MAX_PCT = 150.0  # 15-20 s
THROTTLE_P2P_STEADY_MAX_PCT = 7.0  # 16-20 s at 60 km/h


@dataclass(frozen=True)
class Run:
    speed: list[tuple[float, float]]  # (t [s] from the start, Veh_GroundSpeed [km/h])
    throttle: list[tuple[float, float]]  # (t [s], vcu.ice_throttle_pct [%])
    events: list[str]  # the VCU's model events
    stopped_by: str
    duration_s: float


def run_virtual(doc: dict[str, Any], path: Path) -> tuple[RunResult, MemorySink]:
    """The config ``doc`` (as if read from ``path``) run to its duration in virtual time, no log."""
    sink = MemorySink()
    with Rig(parse_config(doc, path, yaml.safe_dump(doc)), clock=VirtualClock(), log_path=False,
             sinks=[sink]) as rig:
        return rig.run(None), sink


@pytest.fixture(scope="module")
def run() -> Run:
    doc: dict[str, Any] = yaml.safe_load(CONFIG.read_text())
    doc["bus"] = "local:tractor_closed_loop"
    result, sink = run_virtual(doc, CONFIG)
    records = [r for r in sink.signal_records if r.name == "RIG_TractorVehicle"]
    t0 = records[0].log_ns
    speed = [((r.log_ns - t0) / 1e9, float(r.values["Veh_GroundSpeed"])) for r in records]
    throttle = [
        ((r.log_ns - t0) / 1e9, float(r.values["ice_throttle_pct"]))
        for r in sink.node_records
        if r.name == "vcu" and "ice_throttle_pct" in r.values
    ]
    events = [e.text for e in sink.events if e.kind == "model"]
    return Run(speed, throttle, events, result.stats.stopped_by, float(doc["duration_s"]))


def window(series: list[tuple[float, float]], t0: float, t1: float) -> list[float]:
    return [v for t, v in series if t0 <= t <= t1]


def total_variation(values: list[float]) -> float:
    return sum(abs(b - a) for a, b in itertools.pairwise(values))


def test_ice_speed_pi_has_no_limit_cycle_over_can(run: Run) -> None:
    launch = total_variation(window(run.throttle, 1.0, 2.0))
    step = total_variation(window(run.throttle, 10.0, 14.0))
    steady_tv = total_variation(window(run.throttle, 15.0, 20.0))
    steady = window(run.throttle, 16.0, 20.0)
    p2p = max(steady) - min(steady)
    print(
        f"\nthrottle total variation: {launch:.0f} % (1-2 s), {step:.0f} % (10-14 s), {steady_tv:.0f} % "
        f"(15-20 s); peak-to-peak {p2p:.1f} % (16-20 s)"
    )
    assert len(steady) > 300
    assert launch < THROTTLE_TV_LAUNCH_MAX_PCT
    assert step < THROTTLE_TV_STEP_MAX_PCT
    assert steady_tv < THROTTLE_TV_STEADY_MAX_PCT
    assert p2p < THROTTLE_P2P_STEADY_MAX_PCT


def test_the_loop_closes_without_a_safe_state(run: Run) -> None:
    assert run.stopped_by == "duration"
    assert not [e for e in run.events if "SafeState" in e], run.events
    # the mode logic took the tractor off in Start, accelerated and cruised at both speeds
    assert any("Start -> Accelerate" in e for e in run.events)
    assert sum("Accelerate -> Cruise" in e for e in run.events) >= 2
    assert run.speed[-1][0] >= run.duration_s - 0.1


def test_speed_step_30_to_60_kmh_against_the_thesis(run: Run) -> None:
    r = measure(run.speed, run.duration_s)
    print(
        f"\nstep {r.v0_kmh:.2f} -> {r.final_kmh:.2f} km/h: rise {r.rise_s:.2f} s (thesis {THESIS_RISE_S}), "
        f"settling {r.settling_s:.2f} s (thesis {THESIS_SETTLING_S}), steady-state error "
        f"{r.steady_state_error:.4f} (thesis {THESIS_STEADY_STATE_ERROR})"
    )
    assert 25.0 < r.v0_kmh < 35.0  # the first phase held ~30 km/h
    assert r.rise_s == pytest.approx(THESIS_RISE_S, rel=MARGIN)
    assert r.settling_s == pytest.approx(THESIS_SETTLING_S, rel=MARGIN)
    assert r.steady_state_error == pytest.approx(THESIS_STEADY_STATE_ERROR, rel=MARGIN)
    assert not math.isnan(r.rise_s)


def test_measure_on_a_known_response() -> None:
    # a ramp 30 -> 58.68 km/h from 10.5 s to 14.4 s, then flat: 10 %-90 % of it in 0.8 x 3.9 s,
    # inside +-2 % of 58.68 km/h from 14.4 - 1.1736 / 7.354 s, steady-state error 0.022
    rate = (58.68 - 30.0) / 3.9
    speed = [(k / 100.0, 30.0 + rate * min(max(k / 100.0 - 10.5, 0.0), 3.9)) for k in range(2001)]
    r = measure(speed, 20.0)
    assert r.rise_s == pytest.approx(0.8 * 3.9, abs=0.011)
    assert r.settling_s == pytest.approx(14.4 - 0.02 * 58.68 / rate - STEP_AT_S, abs=0.011)
    assert r.steady_state_error == pytest.approx(0.022)


# ------------------------------------------------------------------ grade effect (sec. 4, fig. 4.6)
# configs/tractor_grade.yaml: 44,000 lb, 25 km/h demanded, the grade 0 -> 10 % from 30 to 35 s; the 20 %
# case and 60,000 lb are the same run with the road profile / mass changed. The thesis' sentences:
# "capable of maintaining the desired constant speed of 25 kmph after a slight decrease in the vehicle
# speed up to the road grade of 10 %" -> the dip below 25 km/h after the grade starts is at most
# GRADE_10_DIP_MAX_KMH and the speed is back within +-2 % of 25 km/h at the end (55-60 s);
# "a reduction in the vehicle speed before attaining constant speed at the 20 %" -> a dip larger than
# at 10 % (by GRADE_20_MORE_DIP_KMH at least), then the speed settled: within +-GRADE_20_BAND_KMH of its
# mean over 42-52 s (the motor assisting; from ~53 s, at its SOC reserve, the engine alone, 303.5 kW
# against the ~300 kW the climb takes at the crankshaft, loses speed slowly); "by increasing the
# weight ... to 60,000 pounds ... a significant decrease in the
# vehicle speed at 20 %" -> its lowest speed within 10 s of the grade reaching 20 % (35-45 s) is
# GRADE_60K_LOWER_KMH below the 44,000 lb one.
GRADE_START_S = 30.0
GRADE_FULL_S = 35.0
GRADE_DEMAND_KMH = 25.0
GRADE_10_DIP_MAX_KMH = 1.0  # "slight": 4 % of 25 km/h
GRADE_RETURN_TOL = 0.02  # +-2 %
GRADE_20_MORE_DIP_KMH = 0.5
GRADE_20_BAND_KMH = 1.0  # +-4 % of 25 km/h ...
GRADE_20_SETTLED_S = (42.0, 52.0)  # ... while the motor assists (SOC 50 % -> its 32 % reserve by ~53 s)
GRADE_60K_LOWER_KMH = 5.0  # 20 % of 25 km/h
MASS_60K_KG = 27216.0  # 60,000 lb


@dataclass(frozen=True)
class GradeRun:
    speed: list[tuple[float, float]]  # (t [s], Veh_GroundSpeed [km/h])
    events: list[str]
    stopped_by: str


def run_grade(grade_deg: float, mass_kg: float | None = None, duration_s: float = 60.0) -> GradeRun:
    doc: dict[str, Any] = yaml.safe_load(GRADE_CONFIG.read_text())
    doc["bus"] = "local:tractor_closed_loop_grade"
    doc["duration_s"] = duration_s
    road = doc["nodes"]["road"]["params"]["outputs"]["grade_deg"]
    road["points"] = [[0, 0], [GRADE_START_S, 0], [GRADE_FULL_S, grade_deg]]
    if mass_kg is not None:
        doc["nodes"]["powertrain"]["params"]["vehicle.mass_kg"] = mass_kg
    result, sink = run_virtual(doc, GRADE_CONFIG)
    records = [r for r in sink.signal_records if r.name == "RIG_TractorVehicle"]
    t0 = records[0].log_ns
    speed = [((r.log_ns - t0) / 1e9, float(r.values["Veh_GroundSpeed"])) for r in records]
    events = [e.text for e in sink.events if e.kind == "model"]
    return GradeRun(speed, events, result.stats.stopped_by)


@pytest.fixture(scope="module")
def grade_10() -> GradeRun:
    return run_grade(math.degrees(math.atan(0.10)))


@pytest.fixture(scope="module")
def grade_20() -> GradeRun:
    return run_grade(math.degrees(math.atan(0.20)))


def dip_kmh(run: GradeRun) -> float:
    return GRADE_DEMAND_KMH - min(window(run.speed, GRADE_START_S, run.speed[-1][0]))


def test_grade_10_percent_slight_dip_then_25_kmh(grade_10: GradeRun) -> None:
    assert grade_10.stopped_by == "duration"
    assert not [e for e in grade_10.events if "SafeState" in e], grade_10.events
    before = window(grade_10.speed, 25.0, GRADE_START_S)
    end = window(grade_10.speed, 55.0, 60.0)
    dip, v_end = dip_kmh(grade_10), sum(end) / len(end)
    print(
        f"\n10 %: {min(before):.2f}-{max(before):.2f} km/h before, dip {dip:.2f} km/h, "
        f"{v_end:.2f} km/h at 55-60 s"
    )
    assert all(abs(v - GRADE_DEMAND_KMH) <= GRADE_RETURN_TOL * GRADE_DEMAND_KMH for v in before)  # cruising
    assert 0.0 < dip <= GRADE_10_DIP_MAX_KMH
    assert all(abs(v - GRADE_DEMAND_KMH) <= GRADE_RETURN_TOL * GRADE_DEMAND_KMH for v in end)


def test_grade_20_percent_larger_dip_then_constant(grade_10: GradeRun, grade_20: GradeRun) -> None:
    assert grade_20.stopped_by == "duration"
    assert not [e for e in grade_20.events if "SafeState" in e], grade_20.events
    tail = window(grade_20.speed, *GRADE_20_SETTLED_S)
    mean = sum(tail) / len(tail)
    print(
        f"\n20 %: dip {dip_kmh(grade_20):.2f} km/h (10 %: {dip_kmh(grade_10):.2f}), "
        f"{GRADE_20_SETTLED_S[0]:g}-{GRADE_20_SETTLED_S[1]:g} s {min(tail):.2f}-{max(tail):.2f} km/h, "
        f"mean {mean:.2f}; at 60 s {grade_20.speed[-1][1]:.2f} km/h"
    )
    assert dip_kmh(grade_20) >= dip_kmh(grade_10) + GRADE_20_MORE_DIP_KMH
    assert all(abs(v - mean) <= GRADE_20_BAND_KMH for v in tail)


def test_grade_20_percent_at_60000_lb_is_significantly_slower(grade_20: GradeRun) -> None:
    heavy = run_grade(math.degrees(math.atan(0.20)), MASS_60K_KG, duration_s=45.0)
    low_44 = min(window(grade_20.speed, GRADE_FULL_S, 45.0))
    low_60 = min(window(heavy.speed, GRADE_FULL_S, 45.0))
    print(f"\n20 %, lowest speed 35-45 s: {low_44:.2f} km/h at 44,000 lb, {low_60:.2f} km/h at 60,000 lb")
    assert low_60 <= low_44 - GRADE_60K_LOWER_KMH


# ------------------------------------------------------------------ mode logic in the loop: drive cycle
# configs/tractor_drive_cycle.yaml: ECE R15 (40 km/h top) at 44,000 lb from SOC 33 %, brake pedal in the
# decelerations, park switch in the two long idles. Charge sustaining: SOC above 30 % throughout; every
# mode entered (the VCU's mode events); the speed at the end of each cruise within CYCLE_CRUISE_TOL_KMH
# of the demand. The engine start: the same cycle from SOC 28 % (20 s): the motor cranks the engine
# through gear A (synchroniser Generator, negative rotor torque, gear Neutral) at standstill, the
# engine fires at 600 r/min (the first fired sample at most one 10 ms crank step above it), then the
# tractor drives off.
CYCLE_SOC0_PCT = 33.0
CYCLE_SOC_MIN_PCT = 30.0
CYCLE_CRUISE_ENDS_S = (22.0, 84.0, 154.0, 175.0)  # 15, 32, 40, 35 km/h
CYCLE_CRUISE_TOL_KMH = 1.0
START_SOC0_PCT = 28.0
FIRE_RPM = 600.0
CRANK_STEP_MAX_RPM = 100.0  # 400 Nm x 4 on ~2.5 kg m^2: ~60 r/min per 10 ms


@dataclass(frozen=True)
class CycleRun:
    t: list[float]  # [s]
    plant: list[dict[str, float]]  # powertrain ports per 10 ms
    vcu: list[dict[str, float]]  # vcu ports, same times
    driver: list[dict[str, float]]
    modes: list[tuple[float, str, str]]  # (t [s], from, to) of the VCU's mode events
    stopped_by: str


def run_cycle(soc0_pct: float, duration_s: float) -> CycleRun:
    doc: dict[str, Any] = yaml.safe_load(CYCLE_CONFIG.read_text())
    doc["bus"] = "local:tractor_closed_loop_cycle"
    doc["duration_s"] = duration_s
    doc["nodes"]["powertrain"]["params"]["battery.initial_soc_pct"] = soc0_pct
    result, sink = run_virtual(doc, CYCLE_CONFIG)
    by_node: dict[str, dict[int, dict[str, float]]] = {"powertrain": {}, "vcu": {}, "driver": {}}
    for r in sink.node_records:
        if r.name in by_node:
            by_node[r.name][r.log_ns] = {k: float(v) for k, v in r.values.items()}
    stamps = sorted(set(by_node["powertrain"]) & set(by_node["vcu"]) & set(by_node["driver"]))
    t0 = stamps[0]
    modes = [
        ((e.log_ns - t0) / 1e9, str(e.fields["from"]), str(e.fields["to"]))
        for e in sink.events
        if e.kind == "model" and "from" in e.fields and "to" in e.fields
    ]
    return CycleRun(
        [(ns - t0) / 1e9 for ns in stamps],
        [by_node["powertrain"][ns] for ns in stamps],
        [by_node["vcu"][ns] for ns in stamps],
        [by_node["driver"][ns] for ns in stamps],
        modes,
        result.stats.stopped_by,
    )


@pytest.fixture(scope="module")
def cycle() -> CycleRun:
    return run_cycle(CYCLE_SOC0_PCT, 195.0)


@pytest.fixture(scope="module")
def low_soc_start() -> CycleRun:
    return run_cycle(START_SOC0_PCT, 20.0)


def test_drive_cycle_is_charge_sustaining(cycle: CycleRun) -> None:
    soc = [p["soc_pct"] for p in cycle.plant]
    print(f"\ndrive cycle: SOC {soc[0]:.2f} -> {soc[-1]:.2f} %, lowest {min(soc):.2f} %")
    assert cycle.stopped_by == "duration" and cycle.t[-1] >= 194.9
    assert min(soc) > CYCLE_SOC_MIN_PCT
    assert soc[-1] > soc[0]  # sustained: the cycle ends with at least the charge it began with


def test_drive_cycle_enters_every_mode_and_tracks_the_cruises(cycle: CycleRun) -> None:
    entered = {to for _, _, to in cycle.modes}
    print("\nmodes: " + ", ".join(f"{t:.1f} s {a} -> {b}" for t, a, b in cycle.modes))
    assert {"Start", "Accelerate", "Cruise", "Brake", "ParkCharge"} <= entered
    assert "SafeState" not in entered
    for t_end in CYCLE_CRUISE_ENDS_S:
        i = min(range(len(cycle.t)), key=lambda k: abs(cycle.t[k] - t_end))
        v, demand = cycle.plant[i]["ground_speed_kmh"], cycle.driver[i]["speed_kmh"]
        assert abs(v - demand) <= CYCLE_CRUISE_TOL_KMH, (t_end, v, demand)
        # driving (at 40 km/h the TCU's 5th turns the turbine at ~630 r/min: the open converter needs
        # a ~1 there and the mode logic calls it Accelerate, the motor assisting)
        assert round(cycle.vcu[i]["mode"]) in (ACCELERATE, CRUISE)


def test_engine_start_by_the_motor_below_30_percent_soc(low_soc_start: CycleRun) -> None:
    run = low_soc_start

    def cranking(k: int) -> bool:
        c, p = run.vcu[k], run.plant[k]
        return (
            c["synchro_position"] == SYNCHRO_GENERATOR
            and c["mg_motor_torque_nm"] < 0.0
            and c["gear_request"] == 0.0
            and c["mode"] == START
            and abs(p["ground_speed_kmh"]) < 0.5
        )

    fired = next(k for k in range(len(run.t)) if run.plant[k]["engine_running"] >= 0.5)
    start = fired
    while start > 0 and cranking(start - 1):
        start -= 1
    n_fire = run.plant[fired]["ice_speed_rpm"]
    print(
        f"\nlow-SOC start: cranking from {run.t[start]:.2f} s, fired at {run.t[fired]:.2f} s at "
        f"{n_fire:.0f} r/min (before: {run.plant[fired - 1]['ice_speed_rpm']:.0f}), "
        f"{run.plant[-1]['ground_speed_kmh']:.1f} km/h at {run.t[-1]:.0f} s"
    )
    assert fired - start >= 5, "the motor did not crank the engine before it fired"
    assert run.plant[start]["soc_pct"] < 30.0
    assert FIRE_RPM <= n_fire <= FIRE_RPM + CRANK_STEP_MAX_RPM
    assert run.plant[fired - 1]["ice_speed_rpm"] < FIRE_RPM
    assert max(p["ground_speed_kmh"] for p in run.plant[fired:]) > 10.0  # then the tractor drives
    assert not [m for m in run.modes if m[2] == "SafeState"]
