"""Tractor diesel engine and parallel-shaft gear/clutch mechanism of seed 004, alone.

Printed figures held here (seed 004, Dere 2017), with the margins:
- engine (3.3, Table I): rated power 275.9 kW at the rated 2100 r/min and maximum power 303.5 kW,
  to 1e-9 relative (the table is built on them: T = P / w); the maximum torque 1525 Nm of section
  4 b to 0.05 % (it is read off a simulation plot; the table's maximum is 303.5 kW / w at 1900 r/min
  = 1525.37 Nm); linear interpolation between the table's points and the throttle scaling
  T = theta/100 x T_full to 1e-9 Nm (the model is the table itself); start at 600 r/min and stop
  below 590 r/min (section 4) exactly, at 0.01 r/min either side; eq 3.1 in free mode to 0.1 %.
- mechanism (3.5): the 1:1 pairs (H-D, C-E, F-I) and the 1:4 pair A-G exactly (1e-9); the 25 %
  cap to 1e-9 relative; power conserved through every position (ideal gears, "transfer losses are
  neglected") to 1e-9 relative.
"""

from __future__ import annotations

import math

import pytest

from plant_models.tractor.engine import Engine
from plant_models.tractor.mechanism import Mechanism
from rig.errors import ConfigError

RPM = math.pi / 30.0
RATED_RPM, RATED_KW, MAX_KW, MAX_NM = 2100.0, 275.9, 303.5, 1525.0  # Table I; sec. 4 b
START_RPM, STOP_RPM, IDLE_RPM = 600.0, 590.0, 800.0  # sec. 4 controller parameters; sec. 3.1.5
# engine.yaml's full-load table (chosen points but for 1900 and 2100 r/min, see there)
TABLE_RPM = [600.0, 800.0, 1000.0, 1200.0, 1500.0, 1900.0, 2100.0, 2250.0, 2350.0]
TABLE_NM = [760.0, 950.0, 1150.0, 1500.0, 1500.0, 1525.374480896534, 1254.5956799729693, 640.0, 0.0]


# ---------------------------------------------------------------- engine

def engine_at(speed_rpm: float, throttle_pct: float = 100.0, **over: object) -> Engine:
    e = Engine(dict(over) if over else None)
    e.inputs.update(speed_rpm=speed_rpm, throttle_pct=throttle_pct, enable=1.0)
    e.reset()
    return e


def hand_full_load(n: float) -> float:
    """Linear interpolation between the table's points, written out; held below, 0 above."""
    if n <= TABLE_RPM[0]:
        return TABLE_NM[0]
    for k in range(len(TABLE_RPM) - 1):
        n0, n1 = TABLE_RPM[k], TABLE_RPM[k + 1]
        if n0 <= n <= n1:
            return TABLE_NM[k] + (n - n0) / (n1 - n0) * (TABLE_NM[k + 1] - TABLE_NM[k])
    return 0.0


def test_table_i_rated_power_at_rated_speed() -> None:
    e = engine_at(RATED_RPM)
    assert e.outputs["power_w"] == pytest.approx(RATED_KW * 1e3, rel=1e-9), "Table I: 275.9 kW at 2100 r/min"
    assert e.outputs["full_load_power_w"] == pytest.approx(RATED_KW * 1e3, rel=1e-9)


def test_table_i_maximum_power_and_section_4b_maximum_torque() -> None:
    """A 1 r/min sweep over the whole curve: the maximum power is Table I's, the maximum torque
    section 4 b's, and the maximum power lies before the rated speed (the power bulge)."""
    best_p, best_n, best_t = 0.0, 0.0, 0.0
    e = engine_at(0.0)
    for n in range(0, 2501):
        e.inputs["speed_rpm"] = float(n)
        e.step(0.0, 0.01)
        p, t = e.outputs["power_w"], e.outputs["torque_nm"]
        if p > best_p:
            best_p, best_n = p, float(n)
        best_t = max(best_t, t)
    assert best_p == pytest.approx(MAX_KW * 1e3, rel=1e-9), "Table I: maximum power 303.5 kW"
    assert best_n < RATED_RPM
    assert best_t == pytest.approx(MAX_NM, rel=5e-4), "sec. 4 b: maximum torque 1525 Nm (0.05 %)"


@pytest.mark.parametrize(("n", "t"), list(zip(TABLE_RPM, TABLE_NM, strict=True)))
def test_full_load_table_points_exactly(n: float, t: float) -> None:
    e = engine_at(n)
    assert e.outputs["full_load_torque_nm"] == pytest.approx(t, abs=1e-9)
    assert e.outputs["torque_nm"] == pytest.approx(t, abs=1e-9)


@pytest.mark.parametrize("n", [650.0, 700.0, 900.0, 1111.0, 1350.0, 1700.0, 2000.0, 2200.0, 2300.0, 2349.0])
def test_full_load_linear_between_points(n: float) -> None:
    assert engine_at(n).outputs["torque_nm"] == pytest.approx(hand_full_load(n), abs=1e-9)


def test_full_load_past_high_idle_is_zero_and_held_below_first_point() -> None:
    assert engine_at(2400.0).outputs["torque_nm"] == 0.0
    assert engine_at(3000.0).outputs["torque_nm"] == 0.0
    e = engine_at(700.0)
    e.inputs["speed_rpm"] = 595.0  # still running (above the stop speed), below the table's first point
    e.step(0.0, 0.01)
    assert e.outputs["running"] == 1.0
    assert e.outputs["torque_nm"] == pytest.approx(TABLE_NM[0], abs=1e-9)


@pytest.mark.parametrize("throttle", [0.0, 10.0, 37.5, 50.0, 80.0, 100.0])
@pytest.mark.parametrize("n", [800.0, 1300.0, 1900.0, 2100.0])
def test_throttle_scales_the_full_load_curve(throttle: float, n: float) -> None:
    e = engine_at(n, throttle)
    assert e.outputs["torque_nm"] == pytest.approx(throttle / 100.0 * hand_full_load(n), abs=1e-9)
    assert e.outputs["power_w"] == pytest.approx(e.outputs["torque_nm"] * n * RPM, rel=1e-12)
    assert e.outputs["full_load_torque_nm"] == pytest.approx(hand_full_load(n), abs=1e-9)


def test_throttle_is_clamped_to_0_100() -> None:
    assert engine_at(1500.0, 150.0).outputs["torque_nm"] == pytest.approx(hand_full_load(1500.0), abs=1e-9)
    assert engine_at(1500.0, 150.0).outputs["throttle_pct"] == 100.0
    assert engine_at(1500.0, -20.0).outputs["torque_nm"] == 0.0


def running_after(e: Engine, speed_rpm: float) -> float:
    e.inputs["speed_rpm"] = speed_rpm
    e.step(0.0, 0.01)
    return e.outputs["running"]


def test_start_at_600_stop_below_590_with_hysteresis() -> None:
    e = engine_at(0.0)
    assert e.outputs["running"] == 0.0
    assert e.outputs["torque_nm"] == 0.0
    assert running_after(e, START_RPM - 0.01) == 0.0, "no fire below 600 r/min"
    assert e.outputs["torque_nm"] == 0.0
    assert running_after(e, START_RPM) == 1.0, "fires at 600 r/min"
    assert e.outputs["torque_nm"] > 0.0
    assert running_after(e, 595.0) == 1.0, "keeps running between 590 and 600"
    assert running_after(e, STOP_RPM) == 1.0, "keeps running at 590"
    assert running_after(e, STOP_RPM - 0.01) == 0.0, "stops below 590 r/min"
    assert e.outputs["torque_nm"] == 0.0
    assert running_after(e, 595.0) == 0.0, "does not refire between 590 and 600"
    assert running_after(e, IDLE_RPM) == 1.0


def test_enable_off_cuts_the_fuel() -> None:
    e = engine_at(1500.0)
    assert e.outputs["running"] == 1.0
    e.inputs["enable"] = 0.0
    e.step(0.0, 0.01)
    assert e.outputs["running"] == 0.0
    assert e.outputs["torque_nm"] == 0.0
    e.inputs["enable"] = 1.0  # turning above 600 r/min with fuel back: fires again
    e.step(0.01, 0.01)
    assert e.outputs["running"] == 1.0


def test_free_mode_follows_eq_3_1() -> None:
    """J dw/dt = T_eng - T_load: the speed change over 10 ms against the hand value (0.1 %)."""
    j = 2.5  # engine.yaml crankshaft_inertia_kgm2
    e = engine_at(0.0, 60.0, speed_mode="free", initial_speed_rpm=1000.0)
    e.inputs["load_torque_nm"] = 200.0
    e.reset()
    e.step(0.0, 0.01)
    expected = 1000.0 + (0.6 * hand_full_load(1000.0) - 200.0) / j * 0.01 / RPM
    assert e.outputs["speed_rpm"] == pytest.approx(expected, rel=1e-3)
    assert e.outputs["speed_rpm"] > 1000.0


def test_free_mode_cranked_engine_fires_and_a_stalled_one_stops() -> None:
    e = engine_at(0.0, 20.0, speed_mode="free", initial_speed_rpm=0.0)
    e.inputs["load_torque_nm"] = -500.0  # the motor cranking it
    e.reset()
    t = 0.0
    while e.outputs["speed_rpm"] < START_RPM and t < 5.0:
        assert e.outputs["running"] == 0.0
        e.step(t, 0.01)
        t += 0.01
    assert e.outputs["running"] == 1.0
    e.inputs.update(load_torque_nm=3000.0, throttle_pct=100.0)  # more load than full throttle gives
    while e.outputs["running"] == 1.0 and t < 10.0:
        e.step(t, 0.01)
        t += 0.01
    assert e.outputs["speed_rpm"] < STOP_RPM
    assert e.outputs["torque_nm"] == 0.0
    for _ in range(200):  # stalled: held at rest, not turned backwards by the load
        e.step(t, 0.01)
    assert e.outputs["speed_rpm"] == 0.0


def test_engine_bad_parameters_are_one_line_errors() -> None:
    rated = r"rated_power_kw = 275.9 kW at rated_speed_rpm = 2100.0 within 0.1%"
    with pytest.raises(ConfigError, match=rated):
        Engine({"full_load_torque_nm": [t * (1.1 if k == 6 else 1.0) for k, t in enumerate(TABLE_NM)]})
    with pytest.raises(ConfigError, match=r"maximum power to be max_power_kw = 303.5 kW .* at 1900 r/min"):
        Engine({"full_load_torque_nm": [t * (1.02 if k == 5 else 1.0) for k, t in enumerate(TABLE_NM)]})
    with pytest.raises(ConfigError, match=r'"stop_speed_rpm" less than start_speed_rpm = 600.0, but got 600'):
        Engine({"stop_speed_rpm": 600.0})
    with pytest.raises(ConfigError, match=r'"full_load_speed_rpm" strictly increasing, but point 2 is 700.0'):
        Engine({"full_load_speed_rpm": [600.0, 800.0, 700.0, 1200.0, 1500.0, 1900.0, 2100.0, 2250.0, 2350.0]})
    with pytest.raises(ConfigError, match=r'"speed_mode" must be "imposed" or "free"'):
        Engine({"speed_mode": "fast"})
    with pytest.raises(ConfigError) as exc:
        Engine({"full_load_torque_nm": [-1.0, *TABLE_NM[1:]]})
    assert "\n" not in str(exc.value)
    assert "engine.yaml" in str(exc.value) and "at point 0, but got -1.0" in str(exc.value)


# ---------------------------------------------------------------- mechanism

NEUTRAL, MOTOR, GENERATOR = 0.0, 1.0, 2.0


def mechanism(**inputs: float) -> Mechanism:
    m = Mechanism()
    m.inputs.update(inputs)
    m.reset()
    return m


def test_motor_position_adds_the_torques_one_to_one() -> None:
    m = mechanism(synchroniser=MOTOR, motor_clutch=1.0, input_speed_rpm=1500.0, engine_speed_rpm=1600.0,
                  converter_torque_nm=900.0, motor_torque_nm=250.0, engine_power_available_w=250e3)
    o = m.outputs
    assert o["input_torque_nm"] == pytest.approx(1150.0, abs=1e-9), "H-D and C-E 1:1, F-I 1:1: torques add"
    assert o["motor_speed_rpm"] == pytest.approx(1500.0, abs=1e-9), "motor turns with the transfer shaft"
    assert o["converter_speed_rpm"] == pytest.approx(1500.0, abs=1e-9)
    assert o["engine_load_torque_nm"] == 0.0
    assert o["generator_power_w"] == 0.0
    assert o["motor_torque_transmitted_nm"] == pytest.approx(250.0, abs=1e-9)
    assert (o["motor_coupled"], o["position"]) == (1.0, MOTOR)
    w = 1500.0 * RPM  # power in = power out
    assert o["input_torque_nm"] * w == pytest.approx((900.0 + 250.0) * w, rel=1e-9)
    m.inputs["motor_torque_nm"] = -180.0  # regenerating through C: subtracts
    m.step(0.0, 0.01)
    assert m.outputs["input_torque_nm"] == pytest.approx(720.0, abs=1e-9)


@pytest.mark.parametrize(("sync", "clutch"), [(NEUTRAL, 1.0), (NEUTRAL, 0.0), (MOTOR, 0.0), (GENERATOR, 0.0),
                                              (3.0, 1.0), (-1.0, 1.0)])
def test_decoupled_motor_passes_nothing(sync: float, clutch: float) -> None:
    """Neutral, clutch 1 open, or a position that is none of the three: only the engine drives."""
    o = mechanism(synchroniser=sync, motor_clutch=clutch, input_speed_rpm=1200.0, engine_speed_rpm=1300.0,
                  converter_torque_nm=700.0, motor_torque_nm=300.0, engine_power_available_w=200e3).outputs
    assert o["input_torque_nm"] == pytest.approx(700.0, abs=1e-9)
    assert o["motor_torque_transmitted_nm"] == 0.0
    assert o["motor_speed_rpm"] == 0.0
    assert o["engine_load_torque_nm"] == 0.0
    assert o["motor_coupled"] == 0.0
    assert o["position"] == (sync if sync in (NEUTRAL, MOTOR, GENERATOR) else NEUTRAL)


@pytest.mark.parametrize("n_e", [800.0, 1000.0, 1500.0])
def test_generator_position_is_one_to_four_below_the_cap(n_e: float) -> None:
    """Gear A on G at 1:4, A turning against G: rotor at -4 x engine speed, 4 x rotor torque on the
    crank; power conserved; only the converter's torque reaches the transmission."""
    avail = 300e3
    t_m = 20.0  # charging (positive in the rotor frame through A), well below the cap
    o = mechanism(synchroniser=GENERATOR, motor_clutch=1.0, input_speed_rpm=0.0, engine_speed_rpm=n_e,
                  converter_torque_nm=0.0, motor_torque_nm=t_m, engine_power_available_w=avail).outputs
    assert o["motor_speed_rpm"] == pytest.approx(-4.0 * n_e, abs=1e-9)
    assert o["engine_load_torque_nm"] == pytest.approx(4.0 * t_m, abs=1e-9)
    assert o["motor_torque_transmitted_nm"] == pytest.approx(t_m, abs=1e-9)
    assert o["input_torque_nm"] == 0.0
    p_engine = o["engine_load_torque_nm"] * n_e * RPM
    p_rotor = o["motor_torque_transmitted_nm"] * o["motor_speed_rpm"] * RPM  # < 0: generating
    assert o["generator_power_w"] == pytest.approx(p_engine, rel=1e-9)
    assert p_rotor == pytest.approx(-p_engine, rel=1e-9)
    assert o["generator_power_w"] < 0.25 * avail


@pytest.mark.parametrize(
    ("n_e", "avail"), [(800.0, 80e3), (1200.0, 170e3), (1900.0, 303.5e3), (2100.0, 275.9e3)]
)
def test_generator_takes_at_most_25_pct_of_engine_power(n_e: float, avail: float) -> None:
    o = mechanism(synchroniser=GENERATOR, motor_clutch=1.0, engine_speed_rpm=n_e, motor_torque_nm=400.0,
                  engine_power_available_w=avail).outputs
    assert o["generator_power_limit_w"] == pytest.approx(0.25 * avail, rel=1e-9)
    assert o["generator_power_w"] == pytest.approx(0.25 * avail, rel=1e-9), "400 Nm asks more: capped at 25 %"
    assert o["generator_torque_limit_nm"] == pytest.approx(0.25 * avail / (4.0 * n_e * RPM), rel=1e-9)
    assert o["motor_torque_transmitted_nm"] == pytest.approx(o["generator_torque_limit_nm"], rel=1e-9)
    assert o["engine_load_torque_nm"] == pytest.approx(4.0 * o["generator_torque_limit_nm"], rel=1e-9)


def test_motor_starts_the_engine_through_gear_a_uncapped() -> None:
    """Negative rotor torque through A drives the crank (4 x), whatever the engine's power."""
    o = mechanism(synchroniser=GENERATOR, motor_clutch=1.0, engine_speed_rpm=100.0, motor_torque_nm=-400.0,
                  engine_power_available_w=0.0).outputs
    assert o["engine_load_torque_nm"] == pytest.approx(-1600.0, abs=1e-9)
    assert o["motor_torque_transmitted_nm"] == pytest.approx(-400.0, abs=1e-9)
    assert o["generator_power_w"] < 0.0


def test_no_generating_torque_while_the_engine_stands() -> None:
    o = mechanism(synchroniser=GENERATOR, motor_clutch=1.0, engine_speed_rpm=0.0, motor_torque_nm=200.0,
                  engine_power_available_w=0.0).outputs
    assert o["motor_torque_transmitted_nm"] == 0.0
    assert o["engine_load_torque_nm"] == 0.0


def test_engine_keeps_75_pct_at_full_throttle_while_charging() -> None:
    """Engine and mechanism together: at any running speed the capped generator leaves the engine
    at least 75 % of its full-load torque for itself (the 25 % rule, seen from the crankshaft)."""
    e = engine_at(IDLE_RPM)
    m = mechanism(synchroniser=GENERATOR, motor_clutch=1.0, motor_torque_nm=400.0)
    for n in range(int(IDLE_RPM), 2300, 50):
        e.inputs["speed_rpm"] = float(n)
        e.step(0.0, 0.01)
        m.inputs.update(engine_speed_rpm=float(n), engine_power_available_w=e.outputs["full_load_power_w"])
        m.step(0.0, 0.01)
        net = e.outputs["torque_nm"] - m.outputs["engine_load_torque_nm"]
        assert net == pytest.approx(0.75 * e.outputs["full_load_torque_nm"], rel=1e-9), f"{n} r/min"


def test_mechanism_bad_parameters_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match=r'"generator_rotation" must be -1 or 1, but got 0.5'):
        Mechanism({"generator_rotation": 0.5})
    cap = r'"generator_power_cap_pct" less than or equal to 100.0, but got 120'
    with pytest.raises(ConfigError, match=cap):
        Mechanism({"generator_power_cap_pct": 120.0})
    with pytest.raises(ConfigError, match=r'"generator_gear_ratio" greater than or equal to 0.001, but got'):
        Mechanism({"generator_gear_ratio": 0.0})
