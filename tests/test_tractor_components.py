"""Tractor components of seed 004 (motor/generator, battery, torque converter, transmission), alone.

Printed figures held here (seed 004, Dere 2017):
- motor envelope (sections 3.2.1 and 4): speed [0 1200 2000 3000 4000 5000 6000 6500 10000] r/min,
  torque [400 400 225 150 100 80 70 0 0] Nm, linear between points; 6500 r/min limit (3.1.4);
  torque lag Tc = 0.02 x 2/1.5 s; 91 % efficiency; 100 V / 6500 r/min and 100 V / 400 Nm signals.
  Margin: the printed points exactly (1e-9 Nm), the rest to rounding (1e-9 relative) since the
  model is the table itself; the lag to 0.5 % (ODE3 at h = Tc/27).
- battery (3.2.3, 4): 200 V, 8.1 A h, 0.02 ohm, initial SOC 50 %: SOC against a hand computation
  of the current for a power, to 1e-6 % (constant power: the integration is exact).
- torque converter (3.4): eqs 3.2-3.4 at the curve points they print when evaluated at
  sr = 0 ... 1 at the rated 2400 r/min, to 1e-9 Nm; the lock-up clutch 1:1.
- transmission (3.6): ratios of eq 3.7 exactly; the up thresholds of eq 3.8 at the printed speeds
  (0.01 km/h either side); the down thresholds as capped (see transmission.yaml: the printed ones
  overlap the up thresholds and would chatter), and no chatter around any threshold.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from plant_models.tractor.battery import Battery
from plant_models.tractor.motor_generator import MotorGenerator
from plant_models.tractor.torque_converter import TorqueConverter
from plant_models.tractor.transmission import Transmission
from rig.errors import ConfigError

ENV_RPM = [0.0, 1200.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0, 6500.0, 10000.0]  # seed 004 sec. 4
ENV_NM = [400.0, 400.0, 225.0, 150.0, 100.0, 80.0, 70.0, 0.0, 0.0]
RATIOS = {-1: 5.0, 0: 0.0, 1: 5.0, 2: 2.5, 3: 1.5, 4: 1.0, 5: 0.5}  # eq 3.7
UP_KPH = {1: 10.0, 2: 25.0, 3: 35.0, 4: 45.0}  # eq 3.8 up threshold (5th: 75 is its maximum speed)
DOWN_KPH = {2: 10.0, 3: 25.0, 4: 40.0, 5: 55.0}  # eq 3.8 down threshold, as printed
BAND_KPH = 2.0  # transmission.yaml shift_hysteresis_kph
DWELL_STEPS = 151  # transmission.yaml shift_dwell_s 1.5 s in 10 ms evaluations, and one
FINAL_DRIVE = 5.9  # transmission.yaml final_drive_ratio


# ---------------------------------------------------------------- motor/generator

def motor_at(speed_rpm: float, demand_nm: float, **over: object) -> MotorGenerator:
    m = MotorGenerator(dict(over) if over else None)
    m.inputs.update(speed_rpm=speed_rpm, torque_demand_nm=demand_nm)
    m.reset()
    return m


def settle(m: MotorGenerator, seconds: float = 1.0, dt: float = 0.01) -> None:
    for k in range(round(seconds / dt)):
        m.step(k * dt, dt)


@pytest.mark.parametrize(("n", "t"), list(zip(ENV_RPM, ENV_NM, strict=True)))
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_envelope_printed_points_both_directions(n: float, t: float, sign: float) -> None:
    """At every printed point the limit is the printed torque, motoring and generating, either speed sign."""
    for speed in (n, -n):
        m = motor_at(speed, sign * 1000.0)
        assert m.outputs["torque_available_nm"] == pytest.approx(t, abs=1e-9), f"paper {t} Nm at {n} r/min"
        assert m.outputs["torque_reference_nm"] == pytest.approx(sign * t, abs=1e-9)
        settle(m)
        assert m.outputs["torque_nm"] == pytest.approx(sign * t, abs=1e-6), f"settled torque at {speed} r/min"


def hand_envelope(n: float) -> float:
    """Linear interpolation between the printed points, written out."""
    for k in range(len(ENV_RPM) - 1):
        n0, n1 = ENV_RPM[k], ENV_RPM[k + 1]
        if n0 <= n <= n1:
            return ENV_NM[k] + (n - n0) / (n1 - n0) * (ENV_NM[k + 1] - ENV_NM[k])
    return ENV_NM[-1]


@pytest.mark.parametrize(
    "n", [600.0, 1600.0, 1800.0, 2500.0, 3250.0, 4500.0, 5500.0, 6250.0, 6499.0, 8000.0, 12000.0]
)
def test_envelope_linear_between_points(n: float) -> None:
    m = motor_at(n, 1000.0)
    assert m.outputs["torque_available_nm"] == pytest.approx(hand_envelope(n), rel=1e-9, abs=1e-9)
    # a few written as numbers too: 312.5 Nm at 1600, 187.5 at 2500, 35 at 6250 r/min
    expect = {1600.0: 312.5, 2500.0: 187.5, 6250.0: 35.0}.get(n)
    if expect is not None:
        assert m.outputs["torque_available_nm"] == pytest.approx(expect, abs=1e-9)


def test_demand_inside_envelope_passes_unchanged() -> None:
    for demand in (-150.0, -20.0, 0.0, 33.0, 150.0):
        m = motor_at(3000.0, demand)
        settle(m)
        assert m.outputs["torque_nm"] == pytest.approx(demand, abs=1e-6)


def test_speed_limit_6500() -> None:
    """No torque at or above 6500 r/min in either direction; in free mode the motor never passes it."""
    for n in (6500.0, 6501.0, 7000.0, 9999.0, 10000.0):
        for demand in (400.0, -400.0):
            m = motor_at(n, demand)
            settle(m, 0.2)
            assert m.outputs["torque_nm"] == 0.0 and m.outputs["torque_available_nm"] == 0.0, f"at {n} r/min"
    assert motor_at(6499.0, 400.0).outputs["torque_available_nm"] == pytest.approx(0.14, abs=1e-9)
    lower = motor_at(6200.0, 400.0, speed_limit_rpm=6000.0)  # the limit acts on its own, not only via the LUT
    assert lower.outputs["torque_available_nm"] == 0.0
    m = MotorGenerator({"speed_mode": "free"})
    m.inputs["torque_demand_nm"] = 400.0
    m.reset()
    top = 0.0
    for k in range(2000):  # 20 s at full demand, no load: 0.2 kg m^2 reaches the limit in ~3 s
        m.step(k * 0.01, 0.01)
        top = max(top, m.outputs["speed_rpm"])
    assert 6400.0 < top < 6500.0, f"free-running top speed {top:.1f} r/min, limit 6500"


def test_torque_lag_time_constant() -> None:
    """Tc dT/dt = T_ref - T: 63.2 % of a step after Tc = 0.02 x 2/1.5 s (margin 0.5 %: ODE3, h = Tc/27)."""
    tc = 0.02 * 2 / 1.5
    m = motor_at(1000.0, 200.0)
    steps = 80
    for k in range(steps):
        m.step(k * tc / steps, tc / steps)
    assert m.outputs["torque_nm"] == pytest.approx(200.0 * (1.0 - math.exp(-1.0)), rel=5e-3)


def test_electrical_power_and_voltage_domain() -> None:
    w = 3000.0 * math.pi / 30.0
    m = motor_at(3000.0, 150.0)
    settle(m)
    assert m.outputs["electrical_power_w"] == pytest.approx(150.0 * w / 0.91, rel=1e-6)  # motoring: T w / eta
    m = motor_at(3000.0, -150.0)
    settle(m)
    assert m.outputs["electrical_power_w"] == pytest.approx(-150.0 * w * 0.91, rel=1e-6)  # T w eta
    assert motor_at(6500.0, 0.0).outputs["speed_signal_v"] == pytest.approx(100.0)  # 100/6500 (Fig 3.6)
    assert motor_at(3250.0, 0.0).outputs["speed_signal_v"] == pytest.approx(50.0)
    assert motor_at(1000.0, 400.0).outputs["torque_reference_v"] == pytest.approx(100.0)  # 400/100
    assert motor_at(1000.0, -1000.0).outputs["torque_reference_v"] == pytest.approx(-100.0)


def test_motor_bad_envelope_is_one_line_error() -> None:
    with pytest.raises(ConfigError, match=r'"envelope_speed_rpm" strictly increasing, but point 2 is 1000.0'):
        MotorGenerator({"envelope_speed_rpm": [0.0, 1200.0, 1000.0, *ENV_RPM[3:]]})
    with pytest.raises(ConfigError, match=r'"envelope_torque_nm" must have 9 elements, but got 3'):
        MotorGenerator({"envelope_torque_nm": [1.0, 2.0, 3.0]})
    with pytest.raises(ConfigError, match=r'greater than or equal to 0 at point 1, but got -5.0'):
        MotorGenerator({"envelope_torque_nm": [400.0, -5.0, 225.0, 150.0, 100.0, 80.0, 70.0, 0.0, 0.0]})


# ---------------------------------------------------------------- battery

def test_battery_initial_soc_and_voltage() -> None:
    b = Battery()
    assert b.outputs["soc_pct"] == 50.0  # seed 004: Battery Initial SOC = 50
    assert b.outputs["voltage_v"] == 200.0 and b.outputs["current_a"] == 0.0


@pytest.mark.parametrize(("power_w", "seconds", "current_a", "soc_end_pct"), [
    # I from P = 200 I - 0.02 I^2, the root near P/V; SOC = 50 - 100 I t / (3600 x 8.1)
    (20_000.0, 60.0, 101.02051443, 50.0 - 100.0 * 101.02051443 * 60.0 / 29160.0),   # 29.21389 %
    (-10_000.0, 30.0, -49.75246918, 50.0 + 100.0 * 49.75246918 * 30.0 / 29160.0),   # 55.11857 %
    (1_000.0, 600.0, 5.00250250, 50.0 - 100.0 * 5.00250250 * 600.0 / 29160.0),      # 39.70679 %
])
def test_battery_soc_integration_against_hand(power_w: float, seconds: float, current_a: float,
                                              soc_end_pct: float) -> None:
    b = Battery()
    b.inputs["power_w"] = power_w
    for k in range(round(seconds / 0.1)):
        b.step(k * 0.1, 0.1)
    assert b.outputs["current_a"] == pytest.approx(current_a, abs=1e-7)
    assert b.outputs["voltage_v"] == pytest.approx(200.0 - 0.02 * current_a, abs=1e-8)
    assert b.outputs["power_w"] == pytest.approx(power_w, rel=1e-9)
    assert b.outputs["soc_pct"] == pytest.approx(soc_end_pct, abs=1e-6)


def test_battery_soc_limits() -> None:
    """Empty at the 10 % cut-off: no current out, SOC held; full at 100 %: no current in."""
    b = Battery()
    b.inputs["power_w"] = 50_000.0  # ~256 A: 50 % -> 10 % in ~4.6 min
    for k in range(600):
        b.step(k * 1.0, 1.0)
    assert b.outputs["soc_pct"] == pytest.approx(10.0, abs=1e-12)
    assert b.outputs["current_a"] == 0.0 and b.outputs["limited"] == 1.0
    b.inputs["power_w"] = -5_000.0  # charging is still allowed at the low limit
    b.step(600.0, 1.0)
    assert b.outputs["soc_pct"] > 10.0 and b.outputs["current_a"] < 0.0 and b.outputs["limited"] == 0.0
    full = Battery({"initial_soc_pct": 99.0})
    full.inputs["power_w"] = -50_000.0
    for k in range(100):
        full.step(k * 1.0, 1.0)
    assert full.outputs["soc_pct"] == pytest.approx(100.0, abs=1e-12)
    assert full.outputs["current_a"] == 0.0 and full.outputs["limited"] == 1.0


def test_battery_power_beyond_maximum_is_cut() -> None:
    b = Battery()
    b.inputs["power_w"] = 600_000.0  # above V^2 / 4R = 500 kW
    b.step(0.0, 0.01)
    assert b.outputs["current_a"] == pytest.approx(5000.0)
    assert b.outputs["power_w"] == pytest.approx(500_000.0)
    assert b.outputs["limited"] == 1.0


def test_battery_bad_limits_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match=r'"soc_max_pct" greater than soc_min_pct 60.0, but got 50.0'):
        Battery({"soc_min_pct": 60.0, "soc_max_pct": 50.0})
    with pytest.raises(ConfigError, match=r'"initial_soc_pct" greater than or equal to 10.0, but got 5.0'):
        Battery({"initial_soc_pct": 5.0})


# ---------------------------------------------------------------- torque converter

def converter(engine_rpm: float, turbine_rpm: float, lockup: float = 0.0, lockup_torque: float = 0.0
              ) -> dict[str, float]:
    c = TorqueConverter()
    c.inputs.update(engine_speed_rpm=engine_rpm, turbine_speed_rpm=turbine_rpm, lockup=lockup,
                    lockup_torque_nm=lockup_torque)
    c.step(0.0, 0.01)
    return c.outputs


# sr, T_p = 1000 - 4000 (sr - 0.5)^2 [Nm] (3.3), N_r = 2.5 (1 - sr) (3.4), worked by hand
CURVE = [(0.0, 0.0, 2.5), (0.25, 750.0, 1.875), (0.5, 1000.0, 1.25), (0.6, 960.0, 1.0),
         (0.75, 750.0, 0.625), (0.9, 360.0, 0.25), (1.0, 0.0, 0.0)]


@pytest.mark.parametrize(("sr", "tp", "nr"), CURVE)
def test_converter_curves_at_rated_speed(sr: float, tp: float, nr: float) -> None:
    """At w_eng = w_r = 2400 r/min, eq 3.2 gives T_imp = T_p and eq 3.3 T_turb = N_r T_p."""
    out = converter(2400.0, 2400.0 * sr)
    assert out["speed_ratio"] == pytest.approx(sr, abs=1e-12)
    assert out["primary_torque_nm"] == pytest.approx(tp, abs=1e-9)
    assert out["torque_ratio"] == pytest.approx(nr, abs=1e-9)
    assert out["impeller_torque_nm"] == pytest.approx(tp, abs=1e-9)
    assert out["turbine_torque_nm"] == pytest.approx(nr * tp, abs=1e-9)
    assert out["locked"] == 0.0


def test_converter_speed_squared_scaling() -> None:
    """(3.2): T_imp scales with (w_eng / w_r)^2: at 1200 r/min and sr 0.5, 1000 x 0.25 = 250 Nm."""
    out = converter(1200.0, 600.0)
    assert out["impeller_torque_nm"] == pytest.approx(250.0, abs=1e-9)
    assert out["turbine_torque_nm"] == pytest.approx(312.5, abs=1e-9)
    out = converter(3000.0, 1800.0)  # sr 0.6: 960 x (3000/2400)^2 = 1500 Nm, N_r 1
    assert out["impeller_torque_nm"] == pytest.approx(1500.0, abs=1e-9)
    assert out["turbine_torque_nm"] == pytest.approx(1500.0, abs=1e-9)


def test_lockup_clutch_is_one_to_one() -> None:
    for t in (-300.0, 0.0, 850.0, 1525.0):
        out = converter(1800.0, 1800.0, lockup=1.0, lockup_torque=t)
        assert out["impeller_torque_nm"] == t and out["turbine_torque_nm"] == t
        assert out["torque_ratio"] == 1.0 and out["speed_ratio"] == 1.0 and out["locked"] == 1.0


def test_converter_outside_printed_range() -> None:
    """Overrun brakes the turbine (continuous through sr = 1); engine at rest or turbine reversed:
    the stall values."""
    just_below = converter(2400.0, 2399.0)["turbine_torque_nm"]
    just_above = converter(2400.0, 2401.0)["turbine_torque_nm"]
    assert just_below >= 0.0 >= just_above and abs(just_below - just_above) < 5.0
    over = converter(2400.0, 2880.0)  # turbine 20 % faster: T_p(1/1.2) (1.2)^2 = 800 Nm braking
    assert over["turbine_torque_nm"] == pytest.approx(-800.0, abs=1e-9)
    assert over["impeller_torque_nm"] == pytest.approx(-800.0, abs=1e-9)
    rest = converter(0.0, 0.0)
    assert rest["impeller_torque_nm"] == 0.0 and rest["turbine_torque_nm"] == 0.0
    back = converter(2400.0, -300.0)
    assert back["speed_ratio"] == 0.0 and back["turbine_torque_nm"] == pytest.approx(0.0, abs=1e-9)


def test_converter_bad_curve_is_one_line_error() -> None:
    with pytest.raises(ConfigError, match=r"primary torque T_p of eq 3.3 greater than or equal to 0 "
                                          r"at speed ratio 0, but got -1000 Nm"):
        TorqueConverter({"primary_torque_curvature_nm": 8000.0})


# ---------------------------------------------------------------- transmission

def gearbox(throttle_pct: float = 100.0, **over: object) -> Transmission:
    """A transmission reset at ``throttle_pct``: its throttle filter starts there."""
    m = Transmission(dict(over) if over else None)
    m.inputs["throttle_demand_pct"] = throttle_pct
    m.reset()
    return m


def drive(m: Transmission, v_kph: float, throttle_pct: float = 100.0, steps: int = 1) -> float:
    m.inputs.update(vehicle_speed_kph=v_kph, throttle_demand_pct=throttle_pct)
    for _ in range(steps):
        m.step(0.0, 0.01)
    return m.outputs["gear"]


def test_gear_ratios_and_final_drive() -> None:
    """Eq 3.7 ratios; T_out = Np T_turb (3.5), w_out = w_turb / Np (3.6), then the final drive."""
    speeds = {1: 5.0, 2: 15.0, 3: 30.0, 4: 40.0, 5: 60.0}  # inside each gear's band at full throttle
    seen = {}
    for g, v in speeds.items():
        m = gearbox()
        m.inputs.update(turbine_torque_nm=1000.0, turbine_speed_rpm=2000.0)
        assert drive(m, v) == g
        seen[g] = m.outputs["gear_ratio"]
        assert m.outputs["output_torque_nm"] == pytest.approx(1000.0 * RATIOS[g])
        assert m.outputs["output_speed_rpm"] == pytest.approx(2000.0 / RATIOS[g])
        assert m.outputs["axle_torque_nm"] == pytest.approx(1000.0 * RATIOS[g] * FINAL_DRIVE)
        assert m.outputs["axle_speed_rpm"] == pytest.approx(2000.0 / RATIOS[g] / FINAL_DRIVE)
    m = gearbox()
    m.inputs.update(turbine_torque_nm=1000.0, turbine_speed_rpm=2000.0, selector=-1.0)
    m.step(0.0, 0.01)
    assert m.outputs["gear"] == -1.0
    seen[-1] = m.outputs["gear_ratio"]
    assert m.outputs["output_torque_nm"] == pytest.approx(-5000.0)  # reverse: Np 5, the other way
    assert m.outputs["output_speed_rpm"] == pytest.approx(-400.0)
    m.inputs["selector"] = 0.0
    m.step(0.01, 0.01)
    assert m.outputs["gear"] == 0.0
    seen[0] = m.outputs["gear_ratio"]
    assert m.outputs["output_torque_nm"] == 0.0 and m.outputs["axle_torque_nm"] == 0.0
    assert seen == RATIOS


@pytest.mark.parametrize("g", [1, 2, 3, 4])
def test_upshift_at_printed_speeds(g: int) -> None:
    """At full throttle gear g holds up to the printed up threshold and goes up just past it."""
    m = gearbox()
    for v in np.linspace(0.0, UP_KPH[g], 200):
        drive(m, float(v))
    assert m.outputs["gear"] == g, f"at {UP_KPH[g]} km/h (paper: up threshold of gear {g})"
    assert m.outputs["upshift_speed_kph"] == UP_KPH[g]
    assert drive(m, UP_KPH[g] + 0.01) == g + 1


def effective_down(g: int, throttle: float = 1.0) -> float:
    """The printed down threshold, capped below the gear beneath's up threshold by the band."""
    up_below = UP_KPH[g - 1] * (0.6 + 0.4 * throttle)
    return min(DOWN_KPH[g], up_below - BAND_KPH)


@pytest.mark.parametrize("g", [2, 3, 4, 5])
def test_downshift_thresholds(g: int) -> None:
    """Full throttle: 2nd-5th shift down below 8 / 23 / 33 / 43 km/h (the printed 10 / 25 / 40 / 55,
    capped)."""
    expect = {2: 8.0, 3: 23.0, 4: 33.0, 5: 43.0}[g]
    assert effective_down(g) == expect
    assert expect <= DOWN_KPH[g]
    m = gearbox()
    for v in np.linspace(0.0, UP_KPH[g - 1] + 1.0, 100):  # accelerate into gear g
        drive(m, float(v))
    assert m.outputs["gear"] == g
    assert m.outputs["downshift_speed_kph"] == pytest.approx(expect)
    assert drive(m, expect, steps=DWELL_STEPS) == g  # past the dwell after the upshift into g
    assert drive(m, expect - 0.01) == g - 1


def test_printed_down_thresholds_are_capped() -> None:
    """Why the cap: taken literally, eq 3.8 shifts 3->4 above 35 and 4->3 below 40 km/h (and 4->5 above
    45, 5->4 below 55): in 35-40 and 45-55 km/h no gear is right, the logic would alternate or sit in
    a gear past its up threshold. Here the gear held is steady and inside its own thresholds."""
    for v in (36.0, 38.0, 39.9, 46.0, 50.0, 54.9):
        m = gearbox()
        gears = [drive(m, float(s)) for s in np.linspace(0.0, v, 100)]
        gears += [drive(m, v) for _ in range(200)]
        assert len(set(gears[-200:])) == 1, f"gear alternates at a steady {v} km/h"
        g = int(gears[-1])
        assert m.outputs["downshift_speed_kph"] <= v, f"gear {g} below its down threshold at {v} km/h"
        assert g == 5 or v <= m.outputs["upshift_speed_kph"], f"gear {g} past its up threshold at {v} km/h"


@pytest.mark.parametrize("threshold", [8.0, 10.0, 23.0, 25.0, 33.0, 35.0, 43.0, 45.0])
def test_no_chatter_around_a_threshold(threshold: float) -> None:
    """A speed dithering +-0.9 km/h (less than the 2 km/h band) around any threshold shifts at most once."""
    m = gearbox()
    for v in np.linspace(0.0, threshold, 100):
        drive(m, float(v))
    gears = [drive(m, threshold + 0.9 * math.sin(0.7 * k)) for k in range(500)]
    shifts = sum(1 for a, b in itertools.pairwise(gears) if a != b)
    assert shifts <= 1, f"{shifts} shifts dithering around {threshold} km/h"


def test_sweep_up_and_down_shifts_once_per_gear() -> None:
    m = gearbox()
    up = [drive(m, float(v)) for v in np.linspace(0.0, 70.0, 3000)]
    down = [drive(m, float(v)) for v in np.linspace(70.0, 0.0, 3000)]
    assert up[0] == 1.0 and up[-1] == 5.0 and down[-1] == 1.0
    assert all(b - a in (0.0, 1.0) for a, b in itertools.pairwise(up))
    assert all(a - b in (0.0, 1.0) for a, b in itertools.pairwise(down))
    assert sum(1 for a, b in itertools.pairwise(up) if a != b) == 4


def test_part_throttle_shifts_earlier() -> None:
    """Up thresholds fall linearly with the throttle demand to 60 % of the printed ones at 0 %."""
    for throttle, factor in ((0.0, 0.6), (50.0, 0.8), (100.0, 1.0)):
        for g in (1, 2, 3, 4):
            m = gearbox(throttle)
            for v in np.linspace(0.0, UP_KPH[g] * factor - 0.05, 200):
                drive(m, float(v), throttle)
            assert m.outputs["gear"] == g
            assert m.outputs["upshift_speed_kph"] == pytest.approx(UP_KPH[g] * factor)
            assert drive(m, UP_KPH[g] * factor + 0.05, throttle) == g + 1
    m = gearbox(0.0)
    for v in np.linspace(0.0, 9.0, 50):  # 2nd at light throttle, then a kick-down at 9 km/h
        drive(m, float(v), 0.0)
    assert m.outputs["gear"] == 2.0
    drive(m, 7.5, 0.0, steps=DWELL_STEPS)  # past the dwell after the upshift
    # full throttle: 2nd goes down below 8 km/h, when the filtered demand (time constant 0.5 s) has
    # risen past 87.5 % (down(2) = 10 (0.6 + 0.4 theta) - 2 > 7.5): after 0.5 ln 8 = 1.04 s
    gears = [drive(m, 7.5, 100.0) for _ in range(200)]
    assert gears[-1] == 1.0
    assert gears.index(1.0) * 0.01 == pytest.approx(0.5 * math.log(8.0), abs=0.015)


def test_engaging_drive_at_speed_selects_the_gear_at_once() -> None:
    m = gearbox()
    m.inputs.update(selector=0.0, vehicle_speed_kph=40.0)
    m.step(0.0, 0.01)
    assert m.outputs["gear"] == 0.0
    m.inputs["selector"] = 1.0
    m.step(0.01, 0.01)
    assert m.outputs["gear"] == 4.0  # ideal instantaneous shifts: 1st -> 4th in one evaluation


def test_transmission_bad_params_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match=r'"gear_ratios" 0 for neutral \(gear 0\), but got 1.0'):
        gearbox(gear_ratios=[5.0, 1.0, 5.0, 2.5, 1.5, 1.0, 0.5])
    with pytest.raises(ConfigError, match=r'"upshift_speeds_kph" of gear 3 greater than 25.0, but got 20.0'):
        gearbox(upshift_speeds_kph=[-30.0, 0.0, 10.0, 25.0, 20.0, 45.0, 75.0])
    with pytest.raises(ConfigError, match=r'"shift_hysteresis_kph" greater than or equal to 0.01, but got 0'):
        gearbox(shift_hysteresis_kph=0.0)
    with pytest.raises(ConfigError, match=r'"shift_dwell_s" greater than or equal to 0.0, but got -1.0'):
        gearbox(shift_dwell_s=-1.0)
    with pytest.raises(ConfigError, match=r'"upshift_inhibit_throttle_pct" less than or equal to 100'):
        gearbox(upshift_inhibit_throttle_pct=120.0)
