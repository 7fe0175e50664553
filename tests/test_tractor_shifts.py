"""The tractor TCU's shift-busyness control (plant_models/tractor/transmission.py, issue 14): the
shift map of seed 004 eq 3.8 alone hunts, in the closed loop (its part-throttle thresholds move with
the throttle the VCU's speed loop moves after each shift) and at full load on a grade (the upshifted
gear cannot hold the speed). The rules, each a "chosen" parameter in transmission.yaml:

- no shift in the other direction for ``shift_dwell_s`` (1.5 s) after a shift; the map reads the
  throttle demand through a low-pass of ``shift_throttle_filter_s`` (0.5 s);
- at a demand >= ``upshift_inhibit_throttle_pct`` (90 %) no upshift while the vehicle accelerates
  less than ``upshift_inhibit_accel_mps2`` (0.1 m/s^2), and a downshift taken there holds the lower
  gear while the demand stays high (the composite passes the vehicle acceleration).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from plant_models.tractor.powertrain import Powertrain
from plant_models.tractor.transmission import Transmission
from rig.clock import VirtualClock
from rig.config import parse_config
from rig.loop import Rig
from rig.sinks import MemorySink

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "tractor.yaml"
DT = 0.01  # the rig's period and the shift logic's substep [s]
DWELL_S = 1.5  # transmission.yaml shift_dwell_s
M_44000_LB = 44000 * 0.45359237  # 19958 kg
FULL_POWER = {"ice_enable": 1.0, "ice_throttle_pct": 100.0, "tc_lockup": 1.0, "gear_selector": 1.0}


@dataclass(frozen=True)
class Shift:
    """One gear change: time [s], gear before, gear after."""

    t_s: float
    before: int
    after: int

    @property
    def direction(self) -> int:
        return 1 if self.after > self.before else -1


def shifts_of(gears: list[tuple[float, float]]) -> list[Shift]:
    """The gear changes of (t [s], gear) samples."""
    return [Shift(b[0], round(a[1]), round(b[1])) for a, b in itertools.pairwise(gears) if a[1] != b[1]]


def reversals_within(shifts: list[Shift], seconds: float) -> list[tuple[Shift, Shift]]:
    """Successive shifts in opposite directions less than ``seconds`` apart."""
    return [
        (a, b)
        for a, b in itertools.pairwise(shifts)
        if a.direction != b.direction and b.t_s - a.t_s < seconds - 1e-9
    ]


# ---------------------------------------------------------------- the transmission alone


def gearbox(throttle_pct: float) -> Transmission:
    m = Transmission()
    m.inputs["throttle_demand_pct"] = throttle_pct
    m.reset()
    return m


def test_a_throttle_that_jumps_after_each_shift_does_not_shift_back() -> None:
    """A slow acceleration (0 -> 50 km/h in 30 s) at 30 % demand, and after each shift the demand jumps
    for 0.5 s the way a speed loop answers a ratio step: to 100 % after an upshift (the engine slowed),
    to 0 % after a downshift. On the map alone the jump moves the threshold back across the speed at
    once (2nd -> 1st 10 ms after 1st -> 2nd); here the gears go up once each, 1st to 5th."""
    m = gearbox(30.0)
    t, gears, jump_until, jump_pct = 0.0, [(0.0, 0.0)], -1.0, 30.0
    for v in np.linspace(0.0, 50.0, 3000):
        m.inputs.update(vehicle_speed_kph=float(v), throttle_demand_pct=jump_pct if t < jump_until else 30.0)
        m.step(t, DT)
        t += DT
        g = m.outputs["gear"]
        if g != gears[-1][1] and gears[-1][1] >= 1.0:
            jump_until, jump_pct = t + 0.5, (100.0 if g > gears[-1][1] else 0.0)
        gears.append((t, g))
    shifts = [s for s in shifts_of(gears) if s.before >= 1]
    assert not reversals_within(shifts, DWELL_S), shifts[:10]
    assert [(s.before, s.after) for s in shifts] == [(1, 2), (2, 3), (3, 4), (4, 5)], shifts[:10]


def test_a_real_speed_change_still_shifts_after_the_dwell() -> None:
    """Into 3rd at full throttle (up at 25 km/h), then the speed falls at once to 20 km/h, below 3rd's
    23 km/h: 3rd is held for the dwell, then the first evaluation past it shifts down; a further fall
    shifts down again at once (the same direction: no dwell), 2nd -> 1st below 8 km/h."""
    m = gearbox(100.0)
    t = 0.0
    for v in np.linspace(0.0, 25.5, 100):
        m.inputs["vehicle_speed_kph"] = float(v)
        m.step(t, DT)
        t += DT
    assert m.outputs["gear"] == 3.0
    gears: list[float] = []
    m.inputs["vehicle_speed_kph"] = 20.0
    while m.outputs["gear"] == 3.0 and len(gears) < 300:
        m.step(t, DT)
        t += DT
        gears.append(m.outputs["gear"])
    # the upshift into 3rd came at the last step of the ramp; the dwell ends 1.5 s later
    assert gears[-1] == 2.0
    assert len(gears) * DT == pytest.approx(DWELL_S, abs=0.015)
    assert m.outputs["downshift_speed_kph"] == pytest.approx(8.0)  # in 2nd
    m.inputs["vehicle_speed_kph"] = 7.0
    m.step(t, DT)
    assert m.outputs["gear"] == 1.0  # 10 ms after the downshift into 2nd: the same direction


# ---------------------------------------------------------------- the composite on a grade


@dataclass(frozen=True)
class GradeRun:
    shifts: list[Shift]  # over the first 60 s
    settled_kmh: float  # mean speed over 90-100 s
    spread_kmh: float  # max - min speed over 90-100 s
    final_gears: set[int]  # gears engaged over 60-100 s


def climb(grade_pct: float) -> GradeRun:
    """44,000 lb at full throttle (engine only, motor clutch open, converter locked) from 25 km/h up
    ``grade_pct`` for 100 s."""
    p = Powertrain({"vehicle.mass_kg": M_44000_LB, "vehicle.initial_speed_kmh": 25.0})
    p.inputs.update(FULL_POWER, motor_clutch=0.0, grade_deg=math.degrees(math.atan(grade_pct / 100.0)))
    p.reset()
    t, gears, late_gears, tail = 0.0, [(0.0, p.outputs["gear"])], set(), []
    for k in range(10000):
        p.step(t, DT)
        t += DT
        if k < 6000:
            gears.append((t, p.outputs["gear"]))
        else:
            late_gears.add(round(p.outputs["gear"]))
        if k >= 9000:
            tail.append(p.outputs["vehicle_speed_kmh"])
    assert p.outputs["engine_running"] == 1.0
    return GradeRun(shifts_of(gears), sum(tail) / len(tail), max(tail) - min(tail), late_gears)


@pytest.mark.parametrize(
    ("grade_pct", "gear", "lo_kmh", "hi_kmh"),
    [
        (10.0, 3, 38.0, 45.0),  # 3rd past its 35 km/h up threshold: 4th loses 0.5 m/s^2 at 35 km/h
        (20.0, 1, 12.0, 16.0),  # 1st past its 10 km/h: 2nd alone pulls 40 kN < the 41.3 kN of load
    ],
)
def test_no_hunting_at_full_load_on_a_grade(
    grade_pct: float, gear: int, lo_kmh: float, hi_kmh: float
) -> None:
    """On the map alone: 3 <-> 4 every ~15 s on 10 %, 1 <-> 2 every ~2 s on 20 % (the upshifted gear
    slows the tractor to the down threshold). Here at most a handful of shifts in 60 s, never back the
    other way, and the tractor settles in the gear that holds the speed."""
    r = climb(grade_pct)
    assert len(r.shifts) <= 3, r.shifts
    assert len({s.direction for s in r.shifts}) <= 1, r.shifts  # none alternating
    assert r.final_gears == {gear}
    assert lo_kmh < r.settled_kmh < hi_kmh, f"{grade_pct} %: settled at {r.settled_kmh:.2f} km/h"
    assert r.spread_kmh < 0.5


# ---------------------------------------------------------------- the closed loop


def closed_loop_gears() -> list[tuple[float, float]]:
    doc: dict[str, Any] = yaml.safe_load(CONFIG.read_text())
    doc["bus"] = "local:tractor_shifts"
    cfg = parse_config(doc, CONFIG, yaml.safe_dump(doc))
    sink = MemorySink()
    with Rig(cfg, clock=VirtualClock(), log_path=False, sinks=[sink]) as rig:
        result = rig.run(None)
    assert result.stats.stopped_by == "duration"
    records = [r for r in sink.signal_records if r.name == "TCU_Feedback"]
    t0 = records[0].log_ns
    return [((r.log_ns - t0) / 1e9, float(r.values["Trans_Gear"])) for r in records]


def test_closed_loop_does_not_hunt() -> None:
    """configs/tractor.yaml (20 s: 0 -> 30 km/h, 30 -> 60 km/h at 10 s) in virtual time: on the map
    alone TCU_Feedback.Trans_Gear changes 95 times (1 <-> 2, 2 <-> 3, 3 <-> 4, 4 <-> 5 every few cycles
    while accelerating); here 7: up through the gears once, 5 -> 4 as the demand rises before the
    step and back to 5th after it."""
    gears = closed_loop_gears()
    assert gears[-1][0] > 19.0
    shifts = [s for s in shifts_of(gears) if s.before >= 1]
    assert len(shifts) <= 10, shifts
    assert not reversals_within(shifts, DWELL_S), shifts[:20]
    assert round(gears[-1][1]) == 5  # cruising at ~59 km/h in top gear
