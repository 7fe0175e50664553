"""The tractor VCU (controllers/tractor, seed 004 sec. 3.1) driven alone with scripted inputs.

No plant: each test sets the VCU's input ports as the DBC signals would bring them and steps it at the
rig's 10 ms period. What is held: the four modes entered from the inputs the thesis names (speed,
brake pedal, SOC, park switch; sec. 3.1.1) with their events; the engine start by the motor at
SOC < 30 %; the thesis' PI gains and scalings (sec. 3.1.2-3.1.7, sec. 4); the charge controller's 20 %
power cap and no charge at 100 % SOC (sec. 3.1.3); each safe state from its cause, latched until the
park switch; every output within the range of the DBC signal it is bound to in configs/tractor.yaml.
"""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Any

import cantools
import pytest
import yaml

from controllers.tractor.modes import (
    ACCELERATE,
    BRAKE,
    CRUISE,
    PARK_CHARGE,
    REASON_E2E_ERROR,
    REASON_FEEDBACK_TIMEOUT,
    REASON_IMPLAUSIBLE_SPEED,
    REASON_NONE,
    SAFE_STATE,
    START,
    ModeInputs,
)
from controllers.tractor.vcu import (
    MG_GENERATOR,
    MG_MOTOR,
    MG_OFF,
    RANGE_DRIVE,
    RANGE_NEUTRAL,
    RANGE_REVERSE,
    SYNCHRO_GENERATOR,
    SYNCHRO_MOTOR,
    SYNCHRO_NEUTRAL,
    TractorVCU,
)
from rig.model import ModelEvent
from rig.registry import resolve_model

ROOT = Path(__file__).resolve().parents[1]
DT = 0.01  # the rig's period in configs/tractor.yaml [s]


class Bench:
    """The VCU with healthy feedback, stepped in 10 ms steps; ``run`` sets inputs, then steps.

    A ground speed is ramped to at ``RAMP_KMH_PER_S`` (a jump is implausible, see the safe-state
    tests); unless a test sets ``mg_speed_rpm`` itself, the rotor turns as the synchroniser the VCU
    commands couples it: to the wheels through the gear (Motor), at -4 x the engine (Generator), else 0.
    """

    RAMP_KMH_PER_S = 20.0

    def __init__(self, **params: Any) -> None:
        self.vcu = TractorVCU(params or None)
        self.t = 0.0
        self.vcu.inputs.update(soc_pct=50.0, gear=1.0, mg_torque_available_nm=400.0, battery_voltage_v=200.0)
        self.events: list[ModelEvent] = []
        self.mg_manual = False
        self.speed_target = 0.0

    def run(self, seconds: float, **inputs: float) -> dict[str, float]:
        u = self.vcu.inputs
        if "ground_speed_kmh" in inputs:
            self.speed_target = inputs.pop("ground_speed_kmh")
        if "mg_speed_rpm" in inputs:
            self.mg_manual = True
        u.update(inputs)
        for _ in range(max(1, round(seconds / DT))):
            v = u["ground_speed_kmh"]
            step = self.RAMP_KMH_PER_S * DT
            u["ground_speed_kmh"] = v + max(-step, min(step, self.speed_target - v))
            if not self.mg_manual:
                synchro = self.vcu.outputs["synchro_position"]
                if synchro == SYNCHRO_MOTOR:
                    u["mg_speed_rpm"] = self.vcu.rotor_rpm_at(u["ground_speed_kmh"], round(u["gear"]))
                elif synchro == SYNCHRO_GENERATOR:
                    u["mg_speed_rpm"] = -4.0 * u["ice_speed_rpm"]
                else:
                    u["mg_speed_rpm"] = 0.0
            self.vcu.step(self.t, DT)
            self.t += DT
            self.events.extend(self.vcu.pending_events)
            self.vcu.pending_events.clear()
        return self.vcu.outputs

    @property
    def mode(self) -> int:
        return round(self.vcu.outputs["mode"])

    def transitions(self) -> list[str]:
        return [e.text.split(" (")[0] for e in self.events if e.kind == "mode"]


def engine_running(b: Bench, rpm: float = 1500.0, **inputs: float) -> None:
    """Feedback of a fired engine at ``rpm`` (the VCU latches it as running once it enables the engine)."""
    b.run(0.05, ice_speed_rpm=rpm, ice_torque_nm=400.0, **inputs)


def to_accelerate(b: Bench, speed: float = 30.0, demand: float = 60.0) -> None:
    b.run(0.2, speed_demand_kmh=demand)
    b.run(speed / Bench.RAMP_KMH_PER_S + 0.2, ground_speed_kmh=speed, gear=3.0)
    engine_running(b)
    assert b.mode == ACCELERATE


def to_cruise(b: Bench, engine_rpm: float, **inputs: float) -> None:
    """Cruising at 30 km/h with the engine at ``engine_rpm``; from here the test sets the rotor speed."""
    to_accelerate(b, speed=30.0, demand=30.0)
    b.run(1.5, ice_speed_rpm=engine_rpm, **inputs)
    assert b.mode == CRUISE


# ---------------------------------------------------------------------------------- modes
def test_start_mode_the_motor_drives_from_the_battery_when_soc_above_30() -> None:
    b = Bench()
    out = b.run(0.5, speed_demand_kmh=30.0, soc_pct=50.0)
    assert b.mode == START and b.events == []  # Start is the initial mode: no transition
    assert (
        out["mg_mode"] == MG_MOTOR and out["synchro_position"] == SYNCHRO_MOTOR and out["motor_clutch"] == 1.0
    )
    assert (
        out["mg_motor_torque_nm"] > 300.0
    )  # 30 km/h error: the speed PI saturated, the motor's whole envelope
    assert out["ice_enable"] == 0.0 and out["gear_request"] == RANGE_DRIVE


def test_soc_below_30_at_start_the_motor_starts_the_engine_through_gear_a() -> None:
    b = Bench()
    out = b.run(0.3, speed_demand_kmh=30.0, soc_pct=25.0, ice_speed_rpm=0.0)
    assert b.mode == START
    assert out["synchro_position"] == SYNCHRO_GENERATOR and out["motor_clutch"] == 1.0
    assert out["mg_mode"] == MG_MOTOR and out["mg_motor_torque_nm"] == pytest.approx(
        -400.0
    )  # negative rotor torque
    assert out["ice_enable"] == 1.0 and out["tc_lockup"] == 1.0 and out["gear_request"] == RANGE_NEUTRAL
    # at 590..600 r/min (not yet the start speed) it keeps cranking
    out = b.run(0.1, ice_speed_rpm=595.0, mg_speed_rpm=-4 * 595.0, ice_torque_nm=-50.0)
    assert out["mg_motor_torque_nm"] < 0.0 and out["ice_running"] == 0.0
    # fired above 600 r/min: the engine runs the vehicle, the motor lets go
    out = b.run(0.1, ice_speed_rpm=650.0, mg_speed_rpm=-2600.0, ice_torque_nm=200.0)
    assert out["ice_running"] == 1.0 and b.mode == START
    assert (
        out["mg_mode"] == MG_OFF
        and out["mg_motor_torque_nm"] == 0.0
        and out["synchro_position"] == SYNCHRO_NEUTRAL
    )
    assert out["ice_enable"] == 1.0 and out["gear_request"] == RANGE_DRIVE and out["tc_lockup"] == 0.0
    assert out["ice_throttle_pct"] > 0.0 and out["ice_speed_demand_rpm"] > 800.0
    # below the 590 r/min stop speed it is no longer running: the motor cranks again
    out = b.run(0.1, ice_speed_rpm=580.0, ice_torque_nm=0.0)
    assert out["ice_running"] == 0.0 and out["mg_motor_torque_nm"] < 0.0


def test_start_to_accelerate_to_cruise_and_back_from_the_speed_buffer() -> None:
    b = Bench()
    b.run(0.5, speed_demand_kmh=30.0)
    b.run(0.1, ground_speed_kmh=6.0)
    assert b.mode == START  # 2 km/h: the motor's launch goes on
    b.run(0.4)
    assert b.transitions() == ["Start -> Accelerate"]
    ev = b.events[0]
    assert 5.0 <= float(ev.fields["speed_kmh"]) <= 6.0 and ev.fields["to"] == "Accelerate"  # the 5 km/h exit
    engine_running(b)
    out = b.run(1.0, ground_speed_kmh=15.0, gear=2.0)
    assert b.mode == ACCELERATE  # still 15 km/h below the demand
    assert (
        out["mg_mode"] == MG_MOTOR and out["synchro_position"] == SYNCHRO_MOTOR and out["ice_enable"] == 1.0
    )
    assert out["mg_motor_torque_nm"] > 0.0 and out["ice_speed_demand_rpm"] > 800.0
    # at the demand, speed steady: the buffer mean catches up within its 10 samples -> Cruise
    b.run(0.8, ground_speed_kmh=29.5, gear=3.0)
    assert b.mode == ACCELERATE  # the speed rose: the buffer mean still lags
    out = b.run(1.2)
    assert b.mode == CRUISE
    assert b.transitions()[-1] == "Accelerate -> Cruise"
    assert abs(out["speed_buffer_mean_kmh"] - 29.5) < 0.05
    # the driver asks more: Cruise -> Accelerate
    b.run(0.2, speed_demand_kmh=40.0)
    assert b.transitions()[-1] == "Cruise -> Accelerate"


def test_cruise_the_generator_charges_from_part_of_the_engine_power() -> None:
    b = Bench()
    to_accelerate(b, speed=30.0, demand=30.0)
    out = b.run(1.5, ice_speed_rpm=1900.0, soc_pct=50.0)
    assert b.mode == CRUISE
    assert out["mg_mode"] == MG_GENERATOR and out["synchro_position"] == SYNCHRO_GENERATOR
    assert (
        out["mg_gen_torque_nm"] > 0.0 and out["mg_motor_torque_nm"] == 0.0
    )  # charging = positive rotor torque
    assert out["ice_enable"] == 1.0 and out["gear_request"] == RANGE_DRIVE
    # above the cruise stop SOC (80 %): no charging, the machine off
    out = b.run(0.2, soc_pct=81.0)
    assert out["mg_mode"] == MG_OFF and out["mg_gen_torque_nm"] == 0.0


def test_brake_mode_from_the_brake_pedal_and_back() -> None:
    b = Bench()
    to_accelerate(b)
    out = b.run(0.2, brake_pedal_pct=40.0)
    assert b.mode == BRAKE and b.transitions()[-1] == "Accelerate -> Brake"
    assert out["brake_pct"] == pytest.approx(40.0)  # the master cylinder's demand
    assert out["mg_motor_torque_nm"] == 0.0 and out["mg_mode"] == MG_OFF  # the motor off
    assert out["gear_request"] == RANGE_NEUTRAL  # "the transmission clutch disengages in ... brake mode"
    assert out["ice_enable"] == 1.0 and out["ice_speed_demand_rpm"] == pytest.approx(
        800.0
    )  # engine kept at idle
    assert out["accel_demand"] == 0.0
    b.run(0.2, brake_pedal_pct=3.0)  # hysteresis: still braking above 2 %
    assert b.mode == BRAKE
    out = b.run(0.2, brake_pedal_pct=0.0)
    assert b.mode == ACCELERATE and out["brake_pct"] == 0.0


def test_park_charge_from_the_park_switch_charges_below_30_percent() -> None:
    b = Bench()
    b.run(0.3, speed_demand_kmh=0.0, soc_pct=25.0, ice_speed_rpm=0.0)  # cranking at standstill
    engine_running(b, rpm=900.0)
    out = b.run(0.3, park_switch=1.0)
    assert b.mode == PARK_CHARGE and b.transitions() == ["Start -> ParkCharge"]
    assert out["gear_request"] == RANGE_NEUTRAL and out["brake_pct"] == pytest.approx(30.0)
    assert out["ice_enable"] == 1.0 and out["ice_speed_demand_rpm"] == pytest.approx(
        900.0
    )  # a little above idle
    assert out["mg_mode"] == MG_GENERATOR and out["synchro_position"] == SYNCHRO_GENERATOR
    assert out["mg_gen_torque_nm"] > 0.0
    out = b.run(0.2, soc_pct=35.0)  # charging goes on up to the stop SOC (40 %) ...
    assert out["mg_gen_torque_nm"] > 0.0
    out = b.run(0.2, soc_pct=40.5)  # ... and stops there; the engine stays on ("ICE left turn on")
    assert out["mg_mode"] == MG_OFF and out["mg_gen_torque_nm"] == 0.0 and out["ice_enable"] == 1.0
    out = b.run(0.2, soc_pct=35.0)  # no restart above 30 %
    assert out["mg_gen_torque_nm"] == 0.0
    out = b.run(0.2, soc_pct=29.0)
    assert out["mg_gen_torque_nm"] > 0.0
    # at 900 r/min, not above the 800 r/min the generator needs? it is above: enabled; at 790 r/min it is not
    out = b.run(0.2, ice_speed_rpm=790.0)
    assert out["mg_gen_torque_nm"] == 0.0
    b.run(0.2, park_switch=0.0, ice_speed_rpm=900.0)
    assert b.transitions()[-1] == "ParkCharge -> Start"


def test_park_charge_starts_a_stopped_engine_with_the_motor() -> None:
    b = Bench()
    out = b.run(0.3, park_switch=1.0, soc_pct=50.0, ice_speed_rpm=0.0)
    assert b.mode == PARK_CHARGE
    assert out["mg_motor_torque_nm"] < 0.0 and out["synchro_position"] == SYNCHRO_GENERATOR
    assert out["ice_enable"] == 1.0


def test_park_switch_at_speed_brakes_first() -> None:
    b = Bench()
    to_accelerate(b)
    b.run(0.2, park_switch=1.0)
    assert b.mode == BRAKE
    b.run(2.0, ground_speed_kmh=0.0)
    assert b.mode == PARK_CHARGE


def test_reverse_for_a_negative_speed_demand_at_standstill() -> None:
    b = Bench()
    out = b.run(0.3, speed_demand_kmh=-5.0)
    assert out["gear_request"] == RANGE_REVERSE and out["mg_motor_torque_nm"] > 0.0
    b.run(0.5, ground_speed_kmh=-3.0)
    out = b.run(0.3, speed_demand_kmh=10.0)  # moving backwards: no Drive yet
    assert out["gear_request"] == RANGE_REVERSE and out["accel_demand"] == 0.0


def test_reverse_is_not_engaged_while_moving_forward() -> None:
    b = Bench()
    b.run(1.0, speed_demand_kmh=10.0, ground_speed_kmh=8.0)
    out = b.run(0.3, speed_demand_kmh=-5.0)
    assert out["gear_request"] == RANGE_DRIVE and out["accel_demand"] == 0.0
    out = b.run(1.0, ground_speed_kmh=0.0)
    assert out["gear_request"] == RANGE_REVERSE


def test_power_split_engine_share_and_motor_share_in_accelerate() -> None:
    b = Bench(cruise_error_kmh=0.05)  # stays in Accelerate at the small error below
    to_accelerate(b, speed=30.0, demand=60.0)
    split = b.vcu.split  # a -> engine share: [0, 0.2, 0.5, 1] -> [1, 0.9, 0.8, 0.8] (vcu.yaml)
    out = b.run(0.2)
    assert out["accel_demand"] == 1.0  # 30 km/h below the demand: saturated
    total = 1525.0 + 400.0  # the engine's maximum (sec. 4 b) and MG_TorqueAvailable
    assert out["mg_motor_torque_nm"] == pytest.approx(
        0.2 * total
    )  # the motor's 20 %: the engine ~80 % (sec. 4 b)
    assert out["ice_speed_demand_rpm"] == pytest.approx(1700.0)  # the engine's share at full: the table's top
    out = b.run(0.5, speed_demand_kmh=30.45)  # a small error: a ~ 0.28, the engine share ~0.87
    a = out["accel_demand"]
    assert 0.2 < a < 0.5
    share = split.lookup(a)
    assert 0.8 < share < 0.9
    assert out["mg_motor_torque_nm"] == pytest.approx((1.0 - share) * a * total, rel=1e-6)
    x = share * a * total / 1525.0  # the engine's torque fraction, < 0.5: 800 + 600 x r/min (vcu.yaml table)
    assert x < 0.5
    assert out["ice_speed_demand_rpm"] == pytest.approx(800.0 + 600.0 * x, rel=1e-6)
    # below 30 % SOC the motor gives nothing in Accelerate (the SOC is kept above 30 %)
    out = b.run(0.2, soc_pct=29.0)
    assert out["mg_motor_torque_nm"] == 0.0


# ---------------------------------------------------------------------------------- PI blocks
def test_speed_pi_gains_and_low_pass() -> None:
    b = Bench()
    b.RAMP_KMH_PER_S = 1e9  # the speeds as given
    out = b.run(0.01, speed_demand_kmh=20.1, ground_speed_kmh=20.0)
    # backward Euler: a = Kp e + Ki e dt with e = 0.1 km/h in m/s, Kp 2.2, Ki 0.008
    e = 0.1 / 3.6
    assert out["accel_demand"] == pytest.approx(2.2 * e + 0.008 * e * DT, rel=1e-6)
    # the sensor low-pass (tau 0.05 s): a 1 km/h step is seen as 1 - exp(-dt/tau) of it after one step
    out = b.run(0.01, ground_speed_kmh=21.0)
    assert out["speed_filtered_kmh"] == pytest.approx(20.0 + (1.0 - math.exp(-DT / 0.05)), rel=1e-9)


def test_motor_pi_in_the_100_per_6500_volt_domain() -> None:
    b = Bench()
    demand = b.vcu.rotor_rpm_at(20.0, 1)  # 20 km/h in 1st: 3130 r/min at the rotor
    out = b.run(0.01, speed_demand_kmh=20.0, mg_speed_rpm=demand - 6.5)  # 6.5 r/min = 0.1 V
    e_v = 6.5 * 100.0 / 6500.0
    assert out["mg_motor_torque_nm"] == pytest.approx(
        (500.0 * e_v + 300.0 * e_v * DT) * 400.0 / 100.0, rel=1e-9
    )
    # the rotor speed demand is limited to 6500 r/min
    b2 = Bench()
    out = b2.run(0.01, speed_demand_kmh=60.0, mg_speed_rpm=6500.0 - 6.5)
    assert b2.vcu.rotor_rpm_at(60.0, 1) > 6500.0
    assert out["mg_motor_torque_nm"] == pytest.approx((500.0 * e_v + 300.0 * e_v * DT) * 4.0, rel=1e-9)


def test_ice_and_generator_pi_gains() -> None:
    b = Bench()
    b.run(0.3, speed_demand_kmh=0.0, soc_pct=25.0, ice_speed_rpm=0.0)
    engine_running(b, rpm=900.0, mg_speed_rpm=-3600.0)
    b.run(0.3, park_switch=1.0)
    b.vcu.ice_pi.reset()
    b.vcu.gen_pi.reset()
    # ICE: 10 r/min below the 900 r/min park speed; generator: 10 r/min above 4 x 800 r/min
    out = b.run(0.01, ice_speed_rpm=890.0, mg_speed_rpm=-3210.0)
    e_ice = 10.0 * 0.3  # the error in the PI's unit: r/min x ice_error_per_rpm (vcu.yaml)
    assert out["ice_throttle_pct"] == pytest.approx(100.0 * (0.02 * e_ice + 0.01 * e_ice * DT), rel=1e-9)
    e_v = 10.0 * 100.0 / 10000.0
    assert out["mg_gen_torque_nm"] == pytest.approx((10.0 * e_v + 3.0 * e_v * DT) * 4.0, rel=1e-9)


def test_charge_controller_plus_minus_100_volt_to_400_nm() -> None:
    b = Bench(charge_power_fraction=1.0)
    to_cruise(b, 1900.0)
    b.run(0.3, mg_speed_rpm=-4.0 * 1900.0 - 4000.0)  # the generator PI saturated
    for soc, v_c in ((79.5, 10.0), (78.0, 40.0), (60.0, 100.0)):  # V_c = 20 V/% x (80 % - SOC), <= 100 V
        out = b.run(0.3, soc_pct=soc)
        assert out["charge_voltage_v"] == pytest.approx(v_c)
        cap = 1.0 * 1525.0 / 4.0  # full-load power at 1900 r/min through gear A: 381 Nm at the rotor
        assert out["mg_gen_torque_nm"] == pytest.approx(min(v_c * 400.0 / 100.0, cap), rel=1e-6)
    out = b.run(0.3, soc_pct=99.0)  # above the stop SOC the controller asks a discharge, -100 V at most
    assert out["charge_voltage_v"] == pytest.approx(-100.0) and out["mg_gen_torque_nm"] == 0.0


def test_charging_draws_at_most_20_percent_of_the_engine_power() -> None:
    b = Bench()
    to_cruise(b, 1200.0)
    for n_e in (1200.0, 1900.0):
        out = b.run(1.5, ice_speed_rpm=n_e, mg_speed_rpm=-4 * n_e - 4000.0, soc_pct=50.0)
        assert b.mode == CRUISE and out["charge_voltage_v"] == 100.0  # the controller asks 400 Nm
        full_load_w = {1200.0: 1500.0, 1900.0: 1525.0}[n_e] * n_e * math.pi / 30.0
        gen_w = (
            out["mg_gen_torque_nm"] * 4.0 * n_e * math.pi / 30.0
        )  # rotor torque x rotor speed (gear A 1:4)
        assert gen_w == pytest.approx(0.2 * full_load_w, rel=1e-6)


def test_no_charging_at_100_percent_soc() -> None:
    b = Bench(cruise_charge_stop_soc_pct=100.0, park_charge_stop_soc_pct=100.0)
    to_cruise(b, 1900.0, soc_pct=99.0)
    out = b.run(0.3, mg_speed_rpm=-4.0 * 1900.0 - 4000.0)
    assert out["mg_gen_torque_nm"] > 0.0
    out = b.run(0.3, soc_pct=100.0)
    assert out["charge_voltage_v"] == 0.0 and out["mg_gen_torque_nm"] == 0.0


# ---------------------------------------------------------------------------------- safe states
def assert_safe(out: dict[str, float], reason: int) -> None:
    assert round(out["mode"]) == SAFE_STATE and round(out["safe_state_reason"]) == reason
    assert out["mg_motor_torque_nm"] == 0.0 and out["mg_gen_torque_nm"] == 0.0 and out["mg_mode"] == MG_OFF
    assert out["ice_enable"] == 0.0 and out["ice_throttle_pct"] == 0.0
    assert out["gear_request"] == RANGE_NEUTRAL and out["motor_clutch"] == 0.0
    assert out["brake_pct"] == pytest.approx(30.0)


def release_by_park(b: Bench, reason: int) -> None:
    out = b.run(2.0, ground_speed_kmh=0.0)  # stopped: still latched
    assert_safe(out, reason)
    b.run(0.3, park_switch=1.0)
    assert b.mode == PARK_CHARGE and round(b.vcu.outputs["safe_state_reason"]) == REASON_NONE
    assert b.transitions()[-1] == "SafeState -> ParkCharge"


@pytest.mark.parametrize("message", ["driver", "vehicle", "ice", "mg", "bms", "tcu"])
def test_feedback_timeout_safe_state_latched_until_park(message: str) -> None:
    b = Bench()
    to_accelerate(b)
    out = b.run(0.01, **{f"{message}_timeout": 1.0, f"{message}_valid": 0.0})
    assert_safe(out, REASON_FEEDBACK_TIMEOUT)
    ev = b.events[-1]
    assert ev.kind == "mode" and "FeedbackTimeout" in ev.text and ev.fields["reason"] == "FeedbackTimeout"
    out = b.run(0.5, **{f"{message}_timeout": 0.0, f"{message}_valid": 1.0})  # the message is back
    assert_safe(out, REASON_FEEDBACK_TIMEOUT)
    release_by_park(b, REASON_FEEDBACK_TIMEOUT)


def test_e2e_error_debounced_then_latched() -> None:
    b = Bench()
    to_accelerate(b)
    b.run(0.04, mg_valid=0.0)  # 40 ms invalid: tolerated
    b.run(0.1, mg_valid=1.0)
    assert b.mode == ACCELERATE
    out = b.run(0.06, mg_valid=0.0)  # 50 ms and more
    assert_safe(out, REASON_E2E_ERROR)
    out = b.run(0.3, mg_valid=1.0)
    assert_safe(out, REASON_E2E_ERROR)
    release_by_park(b, REASON_E2E_ERROR)


def test_nothing_commanded_and_no_e2e_error_before_the_first_frames() -> None:
    b = Bench()
    valid = {f"{m}_valid": 0.0 for m in ("driver", "vehicle", "ice", "mg", "bms", "tcu")}
    # no frame yet: the rig's $valid is 0 and the signals at their initial values (SOC 0 %, demand 30 km/h)
    out = b.run(0.5, soc_pct=0.0, speed_demand_kmh=30.0, **valid)
    assert b.mode == START  # start-up, not an E2E error
    assert out["mg_mode"] == MG_OFF and out["mg_motor_torque_nm"] == 0.0 and out["ice_enable"] == 0.0
    assert out["synchro_position"] == SYNCHRO_NEUTRAL and out["tc_lockup"] == 0.0
    valid["bms_valid"] = 1.0
    out = b.run(0.5, **valid)  # one message still missing
    assert out["mg_motor_torque_nm"] == 0.0
    out = b.run(0.1, **dict.fromkeys(valid, 1.0), soc_pct=50.0)
    assert out["mg_motor_torque_nm"] > 0.0  # all received: the motor drives


FEEDBACK = ("driver", "vehicle", "ice", "mg", "bms", "tcu")


def test_a_vcu_switched_on_before_the_bench_waits_for_its_messages() -> None:
    """On a bench the VCU is often on the bus before the rig (another process, seconds later): the rig
    reports ``$timeout`` for a message that has not come yet too. The VCU waits (``first_timeout_s``,
    10 s) instead of latching SafeState; once everything has come it drives."""
    b = Bench()
    missing = {f"{m}_valid": 0.0 for m in FEEDBACK} | {f"{m}_timeout": 1.0 for m in FEEDBACK}
    out = b.run(5.0, soc_pct=0.0, **missing)
    assert b.mode == START and not b.transitions()
    assert out["mg_motor_torque_nm"] == 0.0 and out["ice_enable"] == 0.0
    healthy = {f"{m}_valid": 1.0 for m in FEEDBACK} | {f"{m}_timeout": 0.0 for m in FEEDBACK}
    out = b.run(0.3, soc_pct=50.0, speed_demand_kmh=30.0, **healthy)
    assert b.mode != SAFE_STATE and out["mg_motor_torque_nm"] > 0.0


def test_a_message_never_received_is_a_feedback_timeout_after_first_timeout_s() -> None:
    b = Bench()
    out = b.run(9.9, speed_demand_kmh=30.0, tcu_valid=0.0, tcu_timeout=1.0)
    assert b.mode == START and out["mg_motor_torque_nm"] == 0.0
    out = b.run(0.2)
    assert_safe(out, REASON_FEEDBACK_TIMEOUT)
    ev = b.events[-1]
    assert ev.kind == "mode" and 'message "TCU_Feedback" not received within 10 s of start-up' in ev.text


def test_implausible_ground_speed_jump() -> None:
    b = Bench()
    to_accelerate(b)
    b.RAMP_KMH_PER_S = 1e9  # the values as given, no ramp
    b.run(0.01, ground_speed_kmh=30.5)  # 0.5 km/h in 10 ms = 50 km/h/s: possible (a hard stop, a shift)
    assert b.mode == ACCELERATE
    out = b.run(0.01, ground_speed_kmh=31.5)  # 1 km/h in 10 ms = 100 km/h/s: beyond traction and brakes
    assert_safe(out, REASON_IMPLAUSIBLE_SPEED)
    release_by_park(b, REASON_IMPLAUSIBLE_SPEED)


def test_a_shift_blanks_the_speed_checks_for_its_impact() -> None:
    # the rig's ideal shift is an impact: ground and rotor speed step at once
    # (1-2 upshift: +1.5 km/h in 10 ms)
    b = Bench()
    to_accelerate(b)
    b.RAMP_KMH_PER_S = 1e9
    b.run(0.01, ground_speed_kmh=31.5, gear=4.0)
    b.run(0.2)
    assert b.mode == ACCELERATE
    out = b.run(0.01, ground_speed_kmh=33.0)  # the same jump 0.21 s after the shift, no gear change: blanked
    assert b.mode == ACCELERATE
    b.run(0.2)
    out = b.run(0.01, ground_speed_kmh=34.5)  # 0.42 s after it: implausible
    assert_safe(out, REASON_IMPLAUSIBLE_SPEED)


def test_implausible_motor_speed_against_ground_speed_through_the_gear() -> None:
    b = Bench()
    to_accelerate(b)
    expected = b.vcu.rotor_rpm_at(30.0, 3)  # 1408 r/min in 3rd at 30 km/h
    b.run(0.5, mg_speed_rpm=expected * 1.1)  # within 200 r/min + 15 %
    assert b.mode == ACCELERATE
    b.run(0.2, mg_speed_rpm=expected * 2.0)  # a wrong gear or a slipping clutch: debounced 0.3 s
    assert b.mode == ACCELERATE
    out = b.run(0.2)
    assert_safe(out, REASON_IMPLAUSIBLE_SPEED)
    assert "motor" in b.events[-1].text


# ---------------------------------------------------------------------------------- DBC ranges
def dbc_ranges() -> dict[str, tuple[float, float]]:
    """Each VCU output port bound in configs/tractor.yaml -> its DBC signal's [min, max]."""
    cfg = yaml.safe_load((ROOT / "configs" / "tractor.yaml").read_text())
    db = cantools.database.load_file(str(ROOT / "dbc" / "tractor_hev.dbc"))
    assert isinstance(db, cantools.database.can.Database)
    out: dict[str, tuple[float, float]] = {}
    for port, ref in cfg["nodes"]["vcu"]["outputs"].items():
        msg, sig = ref.split(".")
        s = db.get_message_by_name(msg).get_signal_by_name(sig)
        assert s.minimum is not None and s.maximum is not None
        out[port] = (float(s.minimum), float(s.maximum))
    return out


def test_every_bound_output_stays_within_its_dbc_range_under_random_inputs() -> None:
    ranges = dbc_ranges()
    assert set(ranges) <= set(TractorVCU.OUTPUTS)
    rng = random.Random(14)
    b = Bench()
    lo_hi = {
        "speed_demand_kmh": (-60, 150),
        "brake_pedal_pct": (-10, 120),
        "park_switch": (0, 1),
        "ground_speed_kmh": (-60, 150),
        "ice_speed_rpm": (-100, 4000),
        "ice_torque_nm": (-600, 3000),
        "mg_speed_rpm": (-13000, 13000),
        "mg_torque_available_nm": (-10, 500),
        "soc_pct": (-5, 110),
        "gear": (-1, 5),
    }
    seen: dict[str, set[float]] = {k: set() for k in ranges}
    for _ in range(400):
        inputs = {k: rng.uniform(*v) for k, v in lo_hi.items()}
        inputs["park_switch"] = float(inputs["park_switch"] > 0.8)
        inputs["gear"] = float(round(inputs["gear"]))
        out = b.run(rng.choice((0.01, 0.1, 0.3)), **inputs)
        for port, (lo, hi) in ranges.items():
            assert lo <= out[port] <= hi, (port, out[port])
            seen[port].add(out[port])
        if b.mode == SAFE_STATE:  # back out of the latch now and then, so every mode is visited
            b.run(0.3, park_switch=1.0, ground_speed_kmh=0.0)
    assert len(seen["mg_motor_torque_nm"]) > 1 and len(seen["ice_speed_demand_rpm"]) > 1


def test_outputs_clamped_to_the_dbc_range_when_a_demand_exceeds_it() -> None:
    # a calibration asking beyond ICE_SpeedDemand's 3000 r/min
    b = Bench(ice_speed_demand_rpm=[800.0, 1100.0, 1480.0, 5000.0])
    b.run(1.0, speed_demand_kmh=99.0, ground_speed_kmh=8.0, ice_speed_rpm=1000.0, ice_torque_nm=100.0)
    assert b.mode == ACCELERATE
    out = b.run(0.1)
    assert out["ice_speed_demand_rpm"] == 3000.0


def test_registered_as_a_rig_model() -> None:
    assert resolve_model("tractor.vcu", "test") is TractorVCU


def test_flying_start_by_the_motor_when_a_drive_mode_needs_the_engine() -> None:
    b = Bench()
    b.run(0.2, speed_demand_kmh=20.0)
    b.run(0.8, ground_speed_kmh=8.0)  # the motor launched it; Start -> Accelerate at 5 km/h
    assert b.mode == ACCELERATE
    out = b.run(0.05)
    # the engine does not run: the motor cranks it through gear A, the tractor coasting in its gear
    assert out["synchro_position"] == SYNCHRO_GENERATOR and out["gear_request"] == RANGE_DRIVE
    assert out["tc_lockup"] == 0.0  # no bump start through the lock-up clutch
    assert out["mg_mode"] == MG_MOTOR and out["mg_motor_torque_nm"] < 0.0 and out["ice_enable"] == 1.0
    engine_running(b)
    out = b.run(0.05)
    assert out["gear_request"] == RANGE_DRIVE and out["synchro_position"] == SYNCHRO_MOTOR


def test_converter_locks_for_power_and_the_throttle_follows_the_torque_share() -> None:
    b = Bench()
    to_accelerate(b, speed=20.0, demand=30.0)  # 10 km/h short at constant speed: a hill, a = 1
    b.run(1.0, tc_speed_ratio=0.4)  # the speed buffer settles; the turbine (600 r/min) too slow to lock
    assert b.vcu.outputs["tc_lockup"] == 0.0
    out = b.run(0.5, tc_speed_ratio=0.7, ice_speed_rpm=1700.0)
    assert out["accel_demand"] == 1.0 and out["tc_lockup"] == 0.0  # not yet: 1 s of high demand
    out = b.run(0.6)
    assert out["tc_lockup"] == 1.0
    assert any(e.kind == "lockup" for e in b.events)
    # torque control through the VCU's lug curve: the engine's share 0.8 x (1525 + 400) Nm at 1190 r/min
    out = b.run(0.05, ice_speed_rpm=1190.0)
    full = b.vcu.full_load.lookup(1190.0)
    share = b.vcu.split.lookup(1.0)
    expected = min(1.0, share * (1525.0 + 400.0) / full) * 100.0
    assert out["ice_throttle_pct"] == pytest.approx(expected)
    out = b.run(0.05, ice_speed_rpm=600.0)  # below lockup_release_engine_rpm (650)
    assert out["tc_lockup"] == 0.0


def test_mode_logic_high_power_accelerate_and_the_cruise_dwell() -> None:
    """Cruise -> Accelerate once a >= 0.97 has lasted 0.5 s (a hill at full power); back to Cruise only
    after a < 0.95 has lasted 1 s (vcu.yaml: high_power_*, cruise_max_accel_demand, accelerate_min_s)."""
    logic = TractorVCU(None).logic
    logic.mode = CRUISE

    def step(t: float, a: float) -> None:
        logic.update(t, ModeInputs(25.0, 25.5, 25.0, 0.0, False, 50.0, True, a))

    step(0.0, 0.99)
    step(0.4, 0.99)
    assert logic.mode == CRUISE  # 0.4 s of high power: not yet
    step(0.5, 0.99)
    assert logic.mode == ACCELERATE
    step(0.6, 0.90)  # the motor's assist lowers the demand at once ...
    step(1.5, 0.90)
    assert logic.mode == ACCELERATE  # ... Cruise only after 1 s of it
    step(1.6, 0.90)
    assert logic.mode == CRUISE
