"""The tractor's composite powertrain plant (seed 004 Fig 3.1), closed by test-side drivers.

Printed figures held here (seed 004, Dere 2017):

- Table III, the drawbar pull at 7.81 / 9.54 / 13.13 km/h, 44,000 lb (19958 kg), good concrete
  (C = 20 lb per 1000 lb: RR = GVW C / 1000 = 880 lbf = 3.92 kN):
  thesis model 93.3 / 91.6 / 79.5 kN (reproduced within +-10 %);
  Nebraska OECD test 2107 of the 9370R 100.60 / 82.33 / 59.46 kN (compared, not reproduced).
  What the thesis' numbers imply: tractive force DP + RR = 97.2 / 95.5 / 83.4 kN, power F v = 211 /
  253 / 304 kW at the wheels (304 kW: the engine's 303.5 kW maximum of Table I).
- the engine start through gear A (sec. 3.5): the engine fires at 600 r/min (sec. 4).

The Table III choices (recorded in transmission.yaml, engine.yaml): final drive 5.9, the lug curve's
1200 r/min point at 1500 Nm, the motor adding its envelope torque (sec. 4 b: the engine gives ~80 %
of the torque, the motor the rest), traction coefficient mu_r = 0.9 of eq 3.10 kept. The gear is held
in 1st (``gear_limit`` = 1), although the shift logic of eq 3.8 picks 2nd above 10 km/h: with 2nd at
13.13 km/h no lug curve reproduces Table III. In 2nd the engine turns at 13.13 / (2 x 9.54) = 0.69 of
its 9.54 km/h speed in 1st, yet must give 304 / 253 = 1.2 x the power: the power would have to fall
and rise again over the lug curve; with 9.54 km/h also in 2nd (coming down from 10 km/h) 13.13 km/h
needs 1925 Nm x 2.5 x i_fd >= 16.8 kN m, i_fd >= 8.7, and then 2nd cannot reach its 25 km/h up
threshold below the 2350 r/min high idle (i_fd <= 7.1). The thesis' numbers fit 1st gear at all three
speeds (a Nebraska drawbar test runs in a chosen gear too).

Energy balance margin: 1 % of the energy throughput (outputs sampled at the rig's 10 ms, integrated by
the trapezoid rule, against the plant's 1 ms coupling step).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import cantools
import pytest
import yaml

from plant_models.tractor.powertrain import Powertrain

ROOT = Path(__file__).resolve().parents[1]
M_44000_LB = 44000 * 0.45359237  # 19958 kg
G = 9.81
RR_KN = 0.020 * M_44000_LB * G / 1000.0  # RR = GVW C / 1000, C = 20 (good concrete): 3.92 kN
DT = 0.01  # the rig's period

# Table III (seed 004 sec. 5): speed km/h -> (thesis model DP kN, Nebraska 9370R DP kN)
TABLE_III = {7.81: (93.3, 100.60), 9.54: (91.6, 82.33), 13.13: (79.5, 59.46)}

FULL_POWER = {"ice_enable": 1.0, "ice_throttle_pct": 100.0, "tc_lockup": 1.0, "gear_selector": 1.0}
MOTOR_ASSIST = {"synchro_position": 1.0, "motor_clutch": 1.0, "mg_mode": 1.0, "mg_motor_torque_nm": 400.0}


def plant(params: dict[str, float] | None = None, **inputs: float) -> Powertrain:
    p = Powertrain(params)
    p.inputs.update(inputs)
    p.reset()
    return p


def run(
    p: Powertrain, seconds: float, t0: float = 0.0, each: Callable[[Powertrain, float], None] | None = None
) -> float:
    t = t0
    for _ in range(round(seconds / DT)):
        if each is not None:
            each(p, t)
        p.step(t, DT)
        t += DT
    return t


def drawbar_pull_at(speed_kmh: float) -> tuple[float, Powertrain]:
    """DP [kN] at full power held at ``speed_kmh`` by a load car (a PI on the speed error pulling on
    the drawbar): the mean over the last 2 s of 20 s."""
    p = plant(
        {
            "vehicle.mass_kg": M_44000_LB,
            "vehicle.rolling_coefficient": 0.020,
            "vehicle.initial_speed_kmh": speed_kmh,
        },
        **FULL_POWER,
        **MOTOR_ASSIST,
        gear_limit=1.0,
    )
    integral = [0.0]

    def load_car(q: Powertrain, t: float) -> None:
        err = (q.outputs["vehicle_speed_kmh"] - speed_kmh) / 3.6  # m/s
        integral[0] += err * DT
        q.inputs["drawbar_load_kn"] = max(0.0, 300.0 * err + 300.0 * integral[0])  # kN per m/s, per m

    t = run(p, 18.0, each=load_car)
    dps: list[float] = []
    for _ in range(200):
        load_car(p, t)
        p.step(t, DT)
        t += DT
        dps.append(p.outputs["drawbar_force_kn"])
    return sum(dps) / len(dps), p


def test_table_iii_drawbar_pull() -> None:
    """Table III at 7.81 / 9.54 / 13.13 km/h, 44,000 lb, C = 20: the thesis model's 93.3 / 91.6 / 79.5
    kN within +-10 % (the plant gives 96.7 / 93.6 / 77.7 kN); beside them the Nebraska 9370R's 100.60
    / 82.33 / 59.46 kN.

    The thesis model sits above the tractor at 9.54 and 13.13 km/h because it takes 100 % efficiency
    for the converter, the transmission and the lower powertrain (sec. 6); the overall efficiency that
    brings the model's tractive force to the tractor's, (DP_Nebraska + RR) / (DP_model + RR), is
    ~0.89 and ~0.78 there (physical). At 7.81 km/h the tractor pulls more than the model: the
    efficiency would have to exceed 1 (~1.04), the thesis' "contradiction at the speed of 7.81 km/h".
    """
    # Nebraska:  100.60 / 82.33 / 59.46 kN;  thesis model: 93.3 / 91.6 / 79.5 kN
    efficiency = {}
    for speed, (thesis_kn, nebraska_kn) in TABLE_III.items():
        dp, p = drawbar_pull_at(speed)
        o = p.outputs
        assert o["vehicle_speed_kmh"] == pytest.approx(speed, abs=0.02)  # held by the load car
        assert o["gear"] == 1.0 and o["tc_locked"] == 1.0 and o["engine_running"] == 1.0
        assert o["engine_full_load_torque_nm"] == pytest.approx(o["ice_torque_nm"], rel=1e-9)  # full load
        assert o["mg_torque_nm"] == pytest.approx(o["mg_torque_available_nm"], rel=1e-3)  # the envelope
        assert dp == pytest.approx(thesis_kn, rel=0.10), f"{speed} km/h"
        # DP = T x R / r - RR (sec. 5) with the plant's traction (eq 3.10) and the load car's force
        assert dp == pytest.approx(o["traction_force_kn"] - RR_KN, rel=1e-3)
        assert dp == pytest.approx(o["drawbar_load_force_kn"], abs=0.2)  # + drag and damping, 30 N
        efficiency[speed] = (nebraska_kn + RR_KN) / (dp + RR_KN)
    for speed, eta in efficiency.items():
        assert 0.6 <= eta <= 1.05, f"{speed} km/h: efficiency {eta:.3f}"
    assert efficiency[7.81] > 1.0  # the contradiction: no efficiency can lift the model to the tractor
    assert efficiency[9.54] < 1.0 and efficiency[13.13] < 1.0
    assert efficiency[13.13] < efficiency[9.54] < efficiency[7.81]


def test_grade_steady_speed_loss_at_full_power() -> None:
    """44,000 lb at full throttle (engine only) from 25 km/h for 100 s on 0 %, 10 % and 20 % grades
    (5.71 deg, 11.31 deg): the speed falls with the grade, and each grade's settled speed (the mean of
    the last 40 s; the TCU's upshift inhibit under load keeps the gear that holds the speed, see
    tests/test_tractor_shifts.py) lies below the speed the engine's 303.5 kW x mu_r can hold against the
    load and above a tenth of it. On the flat the tractor is still accelerating past 45 km/h in 5th."""
    settled = {}
    for grade_pct in (0.0, 10.0, 20.0):
        beta = math.atan(grade_pct / 100.0)
        p = plant(
            {"vehicle.mass_kg": M_44000_LB, "vehicle.initial_speed_kmh": 25.0},
            **FULL_POWER,
            grade_deg=math.degrees(beta),
        )
        t = run(p, 60.0)
        speeds: list[float] = []

        def collect(q: Powertrain, _t: float, out: list[float] = speeds) -> None:
            out.append(q.outputs["vehicle_speed_kmh"])

        run(p, 40.0, t, each=collect)
        v = sum(speeds) / len(speeds)
        settled[grade_pct] = v
        load_n = M_44000_LB * G * (math.sin(beta) + 0.015 * math.cos(beta))
        bound_kmh = 303.5e3 * 0.9 / load_n * 3.6
        assert 0.1 * bound_kmh < v < bound_kmh, f"{grade_pct} %: {v:.1f} km/h, bound {bound_kmh:.1f}"
        assert p.outputs["engine_running"] == 1.0
    assert settled[0.0] > 45.0
    assert settled[0.0] > settled[10.0] + 5.0 > settled[20.0] + 10.0
    assert 25.0 < settled[10.0] < 45.0  # 3rd (4th cannot hold 35 km/h)
    assert 5.0 < settled[20.0] < 20.0  # 1st: 2nd alone gives 40 kN < 41.3 kN of load


def test_energy_balance() -> None:
    """Battery energy (V_oc I) + engine work (T_e w_e) = change of kinetic energy + losses, within 1 %
    of the throughput, over an engine start through gear A, a launch through the open converter while
    charging, lock-up, motor assist and braking on a grade. Losses: battery R I^2, machine (DC power -
    shaft power), converter (T_imp w_e - T_turb w_turb), traction (1 - mu_r of eq 3.10), road loads,
    brake, the lock-up / shift impacts; potential energy up the grade."""
    p = plant(
        {"vehicle.mass_kg": 8000.0},
        synchro_position=2.0,
        motor_clutch=1.0,
        mg_mode=2.0,
        mg_gen_torque_nm=-300.0,
        ice_enable=1.0,
    )
    j_e = 1.0 / float(p.engine.p[0])
    j_m = 1.0 / float(p.motor_generator.p[1])
    j_t = float(p.ps[1])
    m = 8000.0
    r_ohm = float(p.battery.p[1])
    voc = float(p.battery.p[0])

    def kinetic(q: Powertrain) -> float:
        o = q.outputs
        v = o["vehicle_speed_kmh"] / 3.6
        w_e = o["engine_speed_rpm"] * math.pi / 30
        w_in = o["input_speed_rpm"] * math.pi / 30
        w_m = o["mg_speed_rpm"] * math.pi / 30
        return 0.5 * (m * v * v + j_e * w_e * w_e + j_t * w_in * w_in + j_m * w_m * w_m)

    def powers(q: Powertrain) -> tuple[float, float]:
        """(sources [W], losses and potential [W])."""
        o = q.outputs
        i = o["battery_current_raw_a"]
        v = o["vehicle_speed_kmh"] / 3.6
        w_e = o["engine_speed_rpm"] * math.pi / 30
        w_turb = o["input_speed_rpm"] * math.pi / 30
        source = voc * i + o["engine_power_kw"] * 1e3
        machine = o["mg_electrical_power_kw"] * 1e3 - o["mg_mechanical_power_kw"] * 1e3
        converter = o["tc_impeller_torque_nm"] * w_e - o["tc_turbine_torque_nm"] * w_turb
        traction = o["wheel_torque_nm"] * v / 0.5 - o["traction_force_kn"] * 1e3 * v
        road = (
            o["rolling_force_kn"] * 1e3
            + o["drag_force_n"]
            + o["damping_force_n"]
            + o["gravity_force_kn"] * 1e3
            + o["brake_force_kn"] * 1e3
            + o["drawbar_load_force_kn"] * 1e3
        ) * v
        return source, r_ohm * i * i + machine + converter + traction + road

    schedule = [  # (until t [s], inputs)
        (2.0, {}),  # the machine cranks the engine through A; it fires at 600 r/min
        (3.0, {"mg_gen_torque_nm": 0.0}),
        (10.0, {"mg_gen_torque_nm": 60.0, "ice_throttle_pct": 50.0, "gear_selector": 1.0, "grade_deg": 2.0}),
        (18.0, {"tc_lockup": 1.0}),
        (26.0, {"mg_mode": 0.0}),
        (30.0, {"ice_throttle_pct": 0.0, "brake_pct": 15.0, "tc_lockup": 0.0}),
    ]
    e0 = kinetic(p)
    loss0 = p.outputs["lockup_loss_kj"] * 1e3
    src, lost, through = 0.0, 0.0, 0.0
    s_prev, l_prev = powers(p)
    t = 0.0
    for until, changes in schedule:
        p.inputs.update(changes)
        while t < until - 1e-9:
            p.step(t, DT)
            t += DT
            s, lo = powers(p)
            src += 0.5 * (s + s_prev) * DT
            lost += 0.5 * (lo + l_prev) * DT
            through += 0.5 * (abs(s) + abs(s_prev)) * DT
            s_prev, l_prev = s, lo
    o = p.outputs
    assert o["engine_running"] == 1.0 and o["gear"] >= 1.0 and o["lockup_loss_kj"] > 0.0
    impacts = o["lockup_loss_kj"] * 1e3 - loss0
    balance = src - (kinetic(p) - e0) - lost - impacts
    assert through > 1e6  # a few MJ went through
    assert abs(balance) < 0.01 * through, f"imbalance {balance:.0f} J of {through:.0f} J"


def test_motor_starts_the_engine_through_the_generator_gear() -> None:
    """Synchroniser at Generator, clutch 1 engaged, the machine motoring (negative rotor torque): the
    rotor turns at -4 x the engine, the engine turns without firing below 600 r/min, fires there, and
    runs on its own after the machine stops (throttle 20 %, converter open, neutral)."""
    p = plant(
        synchro_position=2.0,
        motor_clutch=1.0,
        mg_mode=2.0,
        mg_gen_torque_nm=-300.0,
        ice_enable=1.0,
        ice_throttle_pct=20.0,
    )
    assert p.outputs["ice_speed_rpm"] == 0.0 and p.outputs["engine_running"] == 0.0
    fired_at = None
    t = 0.0
    for _ in range(200):
        p.step(t, DT)
        t += DT
        o = p.outputs
        assert o["mg_speed_rpm"] == pytest.approx(-4.0 * o["ice_speed_rpm"], rel=1e-9, abs=1e-9)
        assert o["mg_state"] == 2.0
        if o["engine_running"] == 0.0:
            assert o["ice_torque_nm"] == 0.0 and o["ice_speed_rpm"] < 600.0 + 1e-9
            assert o["mg_torque_nm"] < 0.0 and o["battery_current_a"] > 0.0  # from the battery
        elif fired_at is None:
            fired_at = o["ice_speed_rpm"]
    assert fired_at is not None and 600.0 <= fired_at < 700.0
    p.inputs.update(mg_mode=0.0, motor_clutch=0.0)
    run(p, 5.0, t)
    o = p.outputs
    assert o["engine_running"] == 1.0 and o["ice_speed_rpm"] > 800.0 and o["ice_torque_nm"] > 0.0
    assert o["mg_state"] == 0.0 and o["mg_torque_nm"] == 0.0


def test_no_start_without_enable() -> None:
    """The same cranking with ICE_Enable = 0: the engine turns past 600 r/min but does not fire."""
    p = plant(synchro_position=2.0, motor_clutch=1.0, mg_mode=2.0, mg_gen_torque_nm=-300.0, ice_enable=0.0)
    run(p, 2.0)
    assert p.outputs["ice_speed_rpm"] > 600.0 and p.outputs["engine_running"] == 0.0


def test_lockup_on_and_off() -> None:
    """Open: the converter's curves (eqs 3.2-3.4) between engine and transmission, speed ratio < 1,
    turbine torque N_r x impeller torque; locked: speed ratio 1, engine and input shaft at one speed,
    the torque 1:1; released again: the engine speeds up away from the input shaft."""
    p = plant(
        {"vehicle.mass_kg": M_44000_LB, "vehicle.initial_speed_kmh": 5.0},
        ice_enable=1.0,
        ice_throttle_pct=100.0,
        gear_selector=1.0,
        tc_lockup=1.0,
    )
    run(p, 0.5)
    p.inputs["tc_lockup"] = 0.0
    run(p, 3.0)
    o = p.outputs
    sr = o["input_speed_rpm"] / o["ice_speed_rpm"]
    assert 0.0 < sr < 1.0 and o["tc_speed_ratio"] == pytest.approx(sr, rel=1e-9) and o["tc_locked"] == 0.0
    tp = 1000.0 - 4000.0 * (sr - 0.5) ** 2  # (3.3)
    assert o["tc_impeller_torque_nm"] == pytest.approx(
        tp * (o["ice_speed_rpm"] / 2400.0) ** 2, rel=1e-9
    )  # (3.2)
    assert o["tc_turbine_torque_nm"] == pytest.approx(2.5 * (1 - sr) * o["tc_impeller_torque_nm"], rel=1e-9)
    speed_open = o["ice_speed_rpm"]
    p.inputs["tc_lockup"] = 1.0
    run(p, 1.0)
    o = p.outputs
    assert o["tc_locked"] == 1.0 and o["tc_speed_ratio"] == 1.0
    assert o["ice_speed_rpm"] == pytest.approx(o["input_speed_rpm"], rel=1e-12)
    assert o["ice_speed_rpm"] < speed_open  # the engine pulled down onto the shaft
    assert o["tc_turbine_torque_nm"] == pytest.approx(o["ice_torque_nm"], rel=1e-12)
    assert o["lockup_loss_kj"] > 0.0
    p.inputs["tc_lockup"] = 0.0
    run(p, 0.5)
    o = p.outputs
    assert o["ice_speed_rpm"] > o["input_speed_rpm"] * 1.05 and o["tc_locked"] == 0.0


def test_outputs_within_dbc_ranges_in_a_full_power_run() -> None:
    """Full power (engine + motor at its envelope, 2200 kg) from rest for 60 s, then charging through
    gear A and braking: every output the config binds to a signal stays inside its DBC range (the rig
    stops a run otherwise); the ground speed clamps at 100 km/h while the vehicle is faster."""
    config = yaml.safe_load((ROOT / "configs" / "tractor.yaml").read_text())
    db = cantools.database.load_file(str(ROOT / "dbc" / "tractor_hev.dbc"))
    assert isinstance(db, cantools.database.can.Database)
    signals = {s.name: s for msg in db.messages for s in msg.signals}
    bound = config["nodes"]["powertrain"]["outputs"]
    p = plant({"vehicle.mass_kg": 2200.0, "vehicle.initial_speed_kmh": 3.0}, **FULL_POWER, **MOTOR_ASSIST)
    seen_fast = [False]

    def check(q: Powertrain, _t: float) -> None:
        for port, ref in bound.items():
            sig = signals[ref.split(".")[1]]
            lo, hi = sig.minimum, sig.maximum
            assert lo is not None and hi is not None
            value = q.outputs[port]
            assert lo <= value <= hi, f"{port} = {value} outside {sig.name}"
        seen_fast[0] = seen_fast[0] or q.outputs["vehicle_speed_kmh"] > 100.0

    t = run(p, 60.0, each=check)
    p.inputs.update(
        synchro_position=2.0, mg_mode=2.0, mg_gen_torque_nm=400.0, brake_pct=100.0, ice_throttle_pct=0.0
    )
    run(p, 20.0, t, each=check)
    assert seen_fast[0]
    assert p.outputs["vehicle_speed_kmh"] == 0.0


def test_mg_state_and_demand_by_mode() -> None:
    """MG_State echoes the mode; Motor applies the motor demand, Generator the generator demand, Off none."""
    base = {
        "synchro_position": 1.0,
        "motor_clutch": 1.0,
        "mg_motor_torque_nm": 100.0,
        "mg_gen_torque_nm": -50.0,
    }
    for mode, torque in ((0.0, 0.0), (1.0, 100.0), (2.0, -50.0)):
        p = plant({"vehicle.initial_speed_kmh": 10.0}, gear_selector=1.0, mg_mode=mode, **base)
        run(p, 1.0)
        assert p.outputs["mg_state"] == mode
        assert p.outputs["mg_torque_nm"] == pytest.approx(torque, rel=1e-6, abs=1e-6)


def test_component_overrides_with_prefix() -> None:
    p = Powertrain({"vehicle.mass_kg": 19958.0, "transmission.final_drive_ratio": 6.0})
    assert p.vehicle.p[0] == 19958.0 and p.transmission.p[23] == 6.0
    from rig.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        Powertrain({"wheels.mass_kg": 1.0})
    assert "wheels.mass_kg" in str(e.value) and "\n" not in str(e.value)
