"""Tractor VCU: the controller block of seed 004 sec. 3.1 (fig. 3.2) as a virtual ECU.

The VCU sees the plant only through ``dbc/tractor_hev.dbc`` (ports bound in configs/tractor.yaml):
driver inputs from ``RIG_TractorDriver``, ground speed from ``RIG_TractorVehicle``, and the ECM, MGU,
BMS and TCU feedback, each with ``$valid`` / ``$timeout``. Its blocks (thesis sec. 3.1 a-g):

a) **mode logic** (:mod:`controllers.tractor.modes`), at the thesis' ``Control Mode Logic TS = 0.1 s``,
   with the speed buffer of the thesis' ``oldspeed`` function (``speed_buffer_length`` samples at TS);
   each transition is a :class:`rig.model.ModelEvent` (kind ``mode``);
b) **vehicle-speed PI** (sec. 3.1.2, fig. 3.4) on the low-passed ground speed ("the low pass filter
   adds transport delay ... from the vehicle speed sensor"): error in m/s, output the acceleration
   demand ``a`` in 0..1 (a fraction of the engine's and the motor's full torque); Kp 2.2 and Ki as
   sec. 4 a (see ``vcu.yaml`` for the 0.08 / 0.008 / parameter-list discrepancy). "The required power
   is divided b/w motor and engine using lookup tables": the engine share ``f_e(a)`` (table
   ``split_engine_share``; ~80 % of the torque in acceleration, sec. 4 b) of the total torque
   ``a (T_e,max + T_m,avail)``; the engine's part becomes an engine speed demand (table
   ``ice_speed_demand_rpm`` of the engine's torque fraction: the open converter turns a higher engine
   speed into a higher impeller torque, eq. 3.2), the motor's part a motor torque demand (the cap of
   the motor PI's output);
c) **battery charge controller** (sec. 3.1.3, fig. 3.5): a charge voltage ``V_c = k (SOC_stop - SOC)``
   limited to -100..+100 V, scaled 400/100 to -400..+400 Nm, 0 at (or above) the stop SOC and always
   at 100 %; the generator draws at most 20 % of the engine's power (here: the VCU's estimate of the
   engine's full-load power at its present speed, ``engine_full_load_*``, the same base as the
   mechanism's 25 % cap);
d) **motor PI** (sec. 3.1.4, fig. 3.6): rotor speed demand and rotor speed scaled 100/6500 to volts,
   Kp 500, Ki 300, control signal -100..+100 V, scaled 400/100 to Nm; speed demand at most 6500 r/min.
   In drive its speed demand is the rotor speed at the driver's speed demand through the engaged
   gear (``wheel_radius_m``, ``final_drive_ratio``, ``gear_ratios``: the VCU's estimate of the
   driveline), its output capped by the split; while it starts the engine (synchroniser at Generator,
   gear A, rotor at -4 x engine speed) the demand is ``-4 x crank_speed_rpm`` (negative rotor torque);
e) **generator PI** (sec. 3.1.5, figs 3.8-3.9): |rotor speed| against ``4 x generator_engine_speed_rpm``
   (the engine held down toward idle), scaled 100/10000 to volts (``V_wref`` 100 V = 10000 r/min),
   Kp 10, Ki 3, output 0..V_c (the charge controller), scaled 400/100 to Nm; enabled only while the
   engine runs above 800 r/min; through gear A the rotor turns backwards, so charging is a positive
   ``MG_GenTorqueDemand`` (DBC);
f) **M/G switch** (sec. 3.1.6, fig. 3.10): ``MG_ModeRequest`` (Motor / Generator / Off), synchroniser
   B (Motor: gear C to the wheels; Generator: gear A from the engine), motor clutch, TC lock-up;
g) **ICE controller** (sec. 3.1.7, figs 3.11-3.12): enable (Run), speed demand (a little above idle
   in ParkCharge), ICE speed PI (Kp 0.02, Ki 0.01 on the error in r/min x ``ice_error_per_rpm``
   0.3, output the throttle fraction 0..1; see vcu.yaml), throttle 0..100 %.

Power lock-up (chosen; sec. 1: "the lock-up clutch of the torque converter ... engages according to
the power requirement at wheels"): the open converter of eqs. 3.2-3.4 passes at most ~500 Nm at the
table's 1700 r/min, so a hill or a drawbar load at 44,000 lb needs the clutch locked: once the speed
PI has asked ``lockup_accel_demand_on`` for ``lockup_delay_s`` without a light vehicle's
acceleration, the converter locks and the ICE controller turns from speed to torque control, the
throttle the engine's torque share through the VCU's lug curve (the engine speed is then the
driveline's); in Cruise the generator charges only at low demand (``cruise_charge_max_accel_demand``).

Gear request: a range (``Trans_GearRequest``): Drive for a forward speed demand, Reverse for a
negative one (taken at standstill), Neutral in Brake and ParkCharge ("the transmission clutch
disengages in two cases, such as brake mode and park-charge mode", sec. 3.5), while the motor starts
the engine, and in SafeState; the TCU (plant) picks the gear.

Engine start: the engine "runs" (``ice_running``) once ``ICE_Speed`` >= 600 r/min with ``ICE_Torque``
> 0 (fired) while enabled, and stops below 590 r/min (sec. 4 controller parameters). The motor
starts it through gear A, at standstill (TC locked, gear Neutral) or, when a drive mode needs the
engine while the vehicle rolls, as a flying start with the tractor coasting in gear on the open
converter (chosen); a start that does not fire in ``crank_timeout_s`` pauses ``crank_retry_s`` and tries again (an event of kind ``start``).

Start-up: until every input message has been received valid once, the VCU commands nothing (all
outputs at their off values) and stays in Start. A message's timeout counts once it has been
received; one not received within ``first_timeout_s`` of start-up is a FeedbackTimeout (AUTOSAR COM's
first timeout: a VCU powered up before the rest of the bench waits for it instead of failing).

Supervision (every VCU step, 10 ms; chosen where the thesis has none): a feedback timeout
(``$timeout`` of any input message) -> FeedbackTimeout; ``$valid`` = 0 without timeout for
``e2e_debounce_s`` after the message was once valid -> E2E_Error; implausible speed -> ImplausibleSpeed:
a ground-speed change beyond ``max_speed_rate_kmh_per_s`` between two received values (beyond the
traction limit), or the motor's speed off the speed the ground speed gives through the engaged gear
(motor coupled to the wheels) by more than ``plausibility_tolerance_rpm`` + ``plausibility_tolerance_frac``
for ``plausibility_debounce_s``. SafeState: torque demands 0, MG Off, fuel cut (ICE Off, throttle 0),
motor clutch open, gear Neutral, brake at ``safe_state_brake_pct``; latched until the park switch
(see :mod:`controllers.tractor.modes`). Every output is clamped into its DBC signal's range.
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import ClassVar

from controllers.blocks import PI, LowPass, Table1D, clamp
from controllers.tractor.modes import (
    ACCELERATE,
    BRAKE,
    CRUISE,
    MODE_NAMES,
    PARK_CHARGE,
    REASON_E2E_ERROR,
    REASON_FEEDBACK_TIMEOUT,
    REASON_IMPLAUSIBLE_SPEED,
    REASON_NONE,
    SAFE_STATE,
    START,
    ModeInputs,
    ModeLogic,
    ModeSettings,
    Transition,
)
from rig.errors import ConfigError
from rig.model import Model, ModelEvent, Port

RAD_PER_S = math.pi / 30.0  # rad/s per r/min

# MG_ModeRequest / MG_State
MG_OFF, MG_MOTOR, MG_GENERATOR = 0, 1, 2
# Synchro_PositionRequest
SYNCHRO_NEUTRAL, SYNCHRO_MOTOR, SYNCHRO_GENERATOR = 0, 1, 2
# Trans_GearRequest
RANGE_REVERSE, RANGE_NEUTRAL, RANGE_DRIVE = -1, 0, 1

# DBC ranges of the outputs (dbc/tractor_hev.dbc)
DBC_RANGES: dict[str, tuple[float, float]] = {
    "ice_enable": (0.0, 1.0),
    "ice_speed_demand_rpm": (0.0, 3000.0),
    "ice_throttle_pct": (0.0, 100.0),
    "mg_mode": (0.0, 2.0),
    "mg_motor_torque_nm": (-400.0, 400.0),
    "mg_gen_torque_nm": (-400.0, 400.0),
    "tc_lockup": (0.0, 1.0),
    "motor_clutch": (0.0, 1.0),
    "synchro_position": (0.0, 2.0),
    "gear_request": (-1.0, 1.0),
    "brake_pct": (0.0, 100.0),
    "mode": (0.0, 5.0),
    "safe_state_reason": (0.0, 3.0),
    "speed_buffer_mean_kmh": (-40.0, 100.0),
}

# the messages supervised: port prefix -> DBC message (for the events)
MESSAGES = {
    "driver": "RIG_TractorDriver",
    "vehicle": "RIG_TractorVehicle",
    "ice": "ECM_ICEFeedback",
    "mg": "MGU_Feedback",
    "bms": "BMS_Battery",
    "tcu": "TCU_Feedback",
}
MESSAGE_PORTS = tuple((name, f"{name}_valid", f"{name}_timeout") for name in MESSAGES)

GEARS = (-1, 0, 1, 2, 3, 4, 5)

# the motor and generator PI blocks' voltage domains (sec. 3.1.4-3.1.5)
MOTOR_V_PER_RPM = 100.0 / 6500.0
GEN_V_PER_RPM = 100.0 / 10000.0
NM_PER_V = 400.0 / 100.0
CONTROL_V = 100.0  # the control signal's limit [V]
GEAR_A_RATIO = 4.0  # engine gear G to machine gear A (sec. 3.5), the rotor turning backwards


class TractorVCU(Model):
    """The tractor's VCU (seed 004 sec. 3.1); see the module docstring."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "speed_demand_kmh": Port("km/h", 0.0, "RIG_TractorDriver.Drv_SpeedDemand (negative: reverse)"),
        "brake_pedal_pct": Port("%", 0.0, "RIG_TractorDriver.Drv_BrakePedal"),
        "park_switch": Port("-", 0.0, "RIG_TractorDriver.Drv_ParkSwitch: 1 = Park"),
        "driver_valid": Port("-", 1.0, "RIG_TractorDriver.$valid"),
        "driver_timeout": Port("-", 0.0, "RIG_TractorDriver.$timeout"),
        "ground_speed_kmh": Port("km/h", 0.0, "RIG_TractorVehicle.Veh_GroundSpeed"),
        "grade_deg": Port("deg", 0.0, "RIG_TractorVehicle.Veh_RoadGrade (logged, not used)"),
        "vehicle_valid": Port("-", 1.0, "RIG_TractorVehicle.$valid"),
        "vehicle_timeout": Port("-", 0.0, "RIG_TractorVehicle.$timeout"),
        "ice_speed_rpm": Port("r/min", 0.0, "ECM_ICEFeedback.ICE_Speed"),
        "ice_torque_nm": Port("Nm", 0.0, "ECM_ICEFeedback.ICE_Torque"),
        "ice_valid": Port("-", 1.0, "ECM_ICEFeedback.$valid"),
        "ice_timeout": Port("-", 0.0, "ECM_ICEFeedback.$timeout"),
        "mg_state": Port("-", 0.0, "MGU_Feedback.MG_State"),
        "mg_speed_rpm": Port("r/min", 0.0, "MGU_Feedback.MG_Speed (rotor frame)"),
        "mg_torque_nm": Port("Nm", 0.0, "MGU_Feedback.MG_Torque (rotor frame)"),
        "mg_torque_available_nm": Port("Nm", 400.0, "MGU_Feedback.MG_TorqueAvailable"),
        "mg_valid": Port("-", 1.0, "MGU_Feedback.$valid"),
        "mg_timeout": Port("-", 0.0, "MGU_Feedback.$timeout"),
        "soc_pct": Port("%", 50.0, "BMS_Battery.Batt_SOC"),
        "battery_voltage_v": Port("V", 200.0, "BMS_Battery.Batt_Voltage"),
        "battery_current_a": Port("A", 0.0, "BMS_Battery.Batt_Current (positive: discharging)"),
        "bms_valid": Port("-", 1.0, "BMS_Battery.$valid"),
        "bms_timeout": Port("-", 0.0, "BMS_Battery.$timeout"),
        "tc_speed_ratio": Port("-", 0.0, "TCU_Feedback.TC_SpeedRatio"),
        "gear": Port("-", 0.0, "TCU_Feedback.Trans_Gear (-1..5)"),
        "tcu_valid": Port("-", 1.0, "TCU_Feedback.$valid"),
        "tcu_timeout": Port("-", 0.0, "TCU_Feedback.$timeout"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "ice_enable": Port("-", 0.0, "VCU_ICECmd.ICE_Enable: 1 Run, 0 Off"),
        "ice_speed_demand_rpm": Port("r/min", 0.0, "VCU_ICECmd.ICE_SpeedDemand"),
        "ice_throttle_pct": Port("%", 0.0, "VCU_ICECmd.ICE_ThrottleDemand (ICE speed PI)"),
        "mg_mode": Port("-", MG_OFF, "VCU_MGCmd.MG_ModeRequest: 0 Off, 1 Motor, 2 Generator"),
        "mg_motor_torque_nm": Port("Nm", 0.0, "VCU_MGCmd.MG_MotorTorqueDemand (rotor frame)"),
        "mg_gen_torque_nm": Port("Nm", 0.0, "VCU_MGCmd.MG_GenTorqueDemand (rotor frame; charging > 0)"),
        "tc_lockup": Port("-", 0.0, "VCU_DrivelineCmd.TC_LockupRequest: 1 Locked"),
        "motor_clutch": Port("-", 0.0, "VCU_DrivelineCmd.MotorClutch_Request: 1 Engaged"),
        "synchro_position": Port(
            "-", SYNCHRO_NEUTRAL, "VCU_DrivelineCmd.Synchro_PositionRequest: 0 N, 1 Motor, 2 Generator"
        ),
        "gear_request": Port("-", RANGE_NEUTRAL, "VCU_DrivelineCmd.Trans_GearRequest: -1 R, 0 N, 1 D"),
        "brake_pct": Port("%", 0.0, "VCU_BrakeCmd.Brake_Demand"),
        "mode": Port("-", START, "VCU_TractorStatus.VCU_OperatingMode"),
        "safe_state_reason": Port("-", REASON_NONE, "VCU_TractorStatus.VCU_SafeStateReason"),
        "speed_buffer_mean_kmh": Port("km/h", 0.0, "VCU_TractorStatus.VCU_SpeedBufferMean"),
        "accel_demand": Port("-", 0.0, "vehicle-speed PI output a, 0..1 (not on the bus)"),
        "charge_voltage_v": Port("V", 0.0, "charge controller output V_c, -100..+100 V (not on the bus)"),
        "ice_running": Port("-", 0.0, "the VCU's engine-running estimate (not on the bus)"),
        "speed_filtered_kmh": Port(
            "km/h", 0.0, "low-passed ground speed, the speed PI's feedback (not on the bus)"
        ),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("vcu.yaml")

    # ------------------------------------------------------------------ parameters
    def _load(self) -> None:
        p = self.params
        n = p.number
        pos = {"minimum": 0.0}
        o = p.origin
        self.ts = n("mode_logic_ts_s", minimum=1e-3)
        self.buffer_len = round(n("speed_buffer_length", minimum=1.0, maximum=1000.0))
        self.settings = ModeSettings(
            start_soc_pct=n("start_soc_pct", minimum=0.0, maximum=100.0),
            start_exit_speed_kmh=n("start_exit_speed_kmh", **pos),
            accelerate_error_kmh=n("accelerate_error_kmh", **pos),
            cruise_error_kmh=n("cruise_error_kmh", **pos),
            trend_kmh=n("speed_trend_kmh", **pos),
            brake_on_pct=n("brake_on_pct", minimum=0.0, maximum=100.0),
            brake_off_pct=n("brake_off_pct", minimum=0.0, maximum=100.0),
            park_max_speed_kmh=n("park_max_speed_kmh", **pos),
            high_power_accel_demand=n("high_power_accel_demand", minimum=0.0, maximum=1.0),
            high_power_s=n("high_power_s", **pos),
            cruise_max_accel_demand=n("cruise_max_accel_demand", minimum=0.0, maximum=1.0),
            accelerate_min_s=n("accelerate_min_s", **pos),
        )
        if self.settings.brake_off_pct > self.settings.brake_on_pct:
            raise ConfigError(
                f'{o}: expected parameter "brake_off_pct" less than or equal to brake_on_pct '
                f"({self.settings.brake_on_pct}), but got {self.settings.brake_off_pct}."
            )
        # vehicle-speed PI and the split
        self.speed_tau = n("speed_filter_tau_s", **pos)
        self.speed_kp = n("speed_kp", **pos)
        self.speed_ki = n("speed_ki", **pos)
        split = p.vector("split_accel_demand")
        self.split = Table1D(
            "split_engine_share", split, p.vector("split_engine_share", length=len(split)), o
        )
        if not all(0.0 <= f <= 1.0 for f in self.split.ys):
            raise ConfigError(
                f'{o}: parameter "split_engine_share" must lie in 0..1, but got {self.split.ys}.'
            )
        fr = p.vector("ice_speed_demand_torque_fraction")
        self.ice_demand = Table1D(
            "ice_speed_demand_rpm", fr, p.vector("ice_speed_demand_rpm", length=len(fr)), o
        )
        self.engine_max_torque = n("engine_max_torque_nm", minimum=1.0)
        # ICE
        self.idle_rpm = n("idle_speed_rpm", **pos)
        self.start_rpm = n("engine_start_rpm", **pos)
        self.stop_rpm = n("engine_stop_rpm", maximum=self.start_rpm, minimum=0.0)
        self.park_rpm = n("park_charge_engine_speed_rpm", minimum=self.idle_rpm)
        self.ice_kp = n("ice_kp", **pos)
        self.ice_ki = n("ice_ki", **pos)
        self.ice_error_per_rpm = n("ice_error_per_rpm", minimum=1e-6)
        self.crank_rpm = n("crank_speed_rpm", minimum=self.start_rpm)
        self.crank_timeout = n("crank_timeout_s", minimum=0.1)
        self.crank_retry = n("crank_retry_s", **pos)
        # motor and generator
        self.mot_kp = n("motor_kp", **pos)
        self.mot_ki = n("motor_ki", **pos)
        self.motor_max_rpm = n("motor_max_speed_rpm", minimum=1.0)
        self.gen_kp = n("generator_kp", **pos)
        self.gen_ki = n("generator_ki", **pos)
        self.gen_enable_rpm = n("generator_enable_engine_rpm", **pos)
        self.gen_engine_rpm = n("generator_engine_speed_rpm", **pos)
        # charge controller
        self.charge_k = n("charge_gain_v_per_pct", **pos)
        self.cruise_stop_soc = n("cruise_charge_stop_soc_pct", minimum=0.0, maximum=100.0)
        self.park_stop_soc = n("park_charge_stop_soc_pct", minimum=0.0, maximum=100.0)
        self.charge_hyst = n("charge_restart_hysteresis_pct", **pos)
        self.charge_max_a = n("cruise_charge_max_accel_demand", minimum=0.0, maximum=1.0)
        self.motor_reserve = n("motor_soc_reserve_pct", minimum=0.0, maximum=50.0)
        self.charge_power_frac = n("charge_power_fraction", minimum=0.0, maximum=1.0)
        fl = p.vector("engine_full_load_speed_rpm")
        self.full_load = Table1D(
            "engine_full_load_torque_nm", fl, p.vector("engine_full_load_torque_nm", length=len(fl)), o
        )
        # driveline estimate
        self.wheel_r = n("wheel_radius_m", minimum=0.01)
        self.final_drive = n("final_drive_ratio", minimum=0.01)
        ratios = p.vector("gear_ratios", length=len(GEARS))
        self.ratios = dict(zip(GEARS, ratios, strict=True))
        # brakes, driveline
        self.park_brake = n("park_brake_pct", minimum=0.0, maximum=100.0)
        self.safe_brake = n("safe_state_brake_pct", minimum=0.0, maximum=100.0)
        self.lockup_cruise = n("lockup_in_cruise", minimum=0.0, maximum=1.0) >= 0.5
        self.lock_on = n("lockup_accel_demand_on", minimum=0.0, maximum=1.0)
        self.lock_off = n("lockup_accel_demand_off", minimum=0.0, maximum=self.lock_on)
        self.lock_delay = n("lockup_delay_s", **pos)
        self.lock_trend = n("lockup_max_trend_kmh", **pos)
        self.lock_min_rpm = n("lockup_min_engine_rpm", **pos)
        self.lock_release_rpm = n("lockup_release_engine_rpm", maximum=self.lock_min_rpm, minimum=0.0)
        self.standstill = n("standstill_speed_kmh", **pos)
        # supervision
        self.e2e_debounce = n("e2e_debounce_s", **pos)
        self.first_timeout = n("first_timeout_s", minimum=0.1)
        self.max_rate = n("max_speed_rate_kmh_per_s", minimum=1.0)
        self.speed_frame_s = n("speed_frame_period_s", minimum=1e-3)
        self.plaus_rpm = n("plausibility_tolerance_rpm", **pos)
        self.plaus_frac = n("plausibility_tolerance_frac", **pos)
        self.plaus_debounce = n("plausibility_debounce_s", **pos)
        self.plaus_settle = n("plausibility_settle_s", **pos)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self._load()
        self.logic = ModeLogic(self.settings)
        self.speed_filter = LowPass(self.speed_tau)
        # the thesis' blocks; limits set per step where the split or the charge controller caps them
        self.speed_pi = PI(self.speed_kp, self.speed_ki, 0.0, 1.0)
        self.ice_pi = PI(self.ice_kp, self.ice_ki, 0.0, 1.0)
        self.motor_pi = PI(self.mot_kp, self.mot_ki, -CONTROL_V, CONTROL_V)
        self.gen_pi = PI(self.gen_kp, self.gen_ki, 0.0, CONTROL_V)
        self.buffer: deque[float] = deque(maxlen=self.buffer_len)
        self.next_tick = 0.0
        self.v = 0.0  # filtered ground speed [km/h]
        self.v_raw = 0.0
        self.v_demand = 0.0
        self.brake_pedal = 0.0
        self.park = False
        self.range = RANGE_DRIVE
        self.ice_running = False
        self.crank_since = math.nan
        self.crank_pause_until = -math.inf
        self.charging_park = False
        self.charging_cruise = True
        self.seen_valid = dict.fromkeys(MESSAGES, False)
        self.invalid_since = dict.fromkeys(MESSAGES, math.inf)
        self.last_speed_value = math.nan
        self.last_speed_t = math.nan
        self.mismatch_since = math.inf
        self.coupled_since = math.inf
        self.gear_seen = 0
        self.shift_t = -math.inf
        self.a = 0.0
        self.v_c = 0.0
        self.ice_demand_rpm = 0.0
        self.locked = False  # the converter locked for power (a hill, a load): torque control
        self.lock_want_since = math.inf
        self.lock_change_t = -math.inf
        self._out: dict[str, float] = {}
        self.outputs.update({k: port.default for k, port in self.OUTPUTS.items()})

    def states(self) -> dict[str, float]:
        return {
            "mode": float(self.logic.mode),
            "accel_demand": self.a,
            "speed_filtered_kmh": self.v,
            "speed_pi_integral": self.speed_pi.integral,
            "ice_running": float(self.ice_running),
            "charge_voltage_v": self.v_c,
        }

    # ------------------------------------------------------------------ step
    def step(self, t: float, dt: float) -> None:
        u = self.inputs
        if u["driver_valid"] >= 0.5:  # else the last good driver inputs are held
            self.v_demand = u["speed_demand_kmh"]
            self.brake_pedal = u["brake_pedal_pct"]
            self.park = u["park_switch"] >= 0.5
        if u["vehicle_valid"] >= 0.5:
            self.v_raw = u["ground_speed_kmh"]
        self.v = self.speed_filter.step(self.v_raw, dt)
        self._engine_state()
        fault = self._supervise(t)
        if fault is not None:
            self._event(self.logic.enter_safe(t, *fault))
        if t + 1e-9 >= self.next_tick:  # the mode logic's own sample time TS
            self.next_tick += self.ts * max(1.0, math.floor((t + 1e-9 - self.next_tick) / self.ts) + 1.0)
            self.buffer.appendleft(
                self.v
            )  # oldspeed: speed_buffer(2:end) = speed_buffer(1:end-1); (1) = speed
            x = ModeInputs(
                self.v,
                self.v_demand,
                self.buffer_mean(),
                self.brake_pedal,
                self.park,
                u["soc_pct"],
                fault is None and self._feedback_healthy(),
                self._engine_demand(),
            )
            self._event(self.logic.update(t, x))
        self._control(t, dt)
        self._publish()

    def _engine_demand(self) -> float:
        """The speed PI's demand for the mode logic: with the converter locked for power ``a`` is a
        torque, in Accelerate of the engine and the motor: as a fraction of the engine's alone,
        ``a (T_e,max + T_m) / T_e,max``, so that Cruise (the engine alone) takes over at the same torque;
        else ``a`` (on the open converter ``a`` sets an engine speed, not a torque)."""
        if self.logic.mode != ACCELERATE or not self.locked:
            return self.a
        u = self.inputs
        soc_ok = u["soc_pct"] > self.settings.start_soc_pct + self.motor_reserve
        m_avail = clamp(u["mg_torque_available_nm"], 0.0, CONTROL_V * NM_PER_V) if soc_ok else 0.0
        return self.a * (self.engine_max_torque + m_avail) / self.engine_max_torque

    def buffer_mean(self) -> float:
        """Mean of the speed buffer [km/h] (the thesis' ``y = mean(speed_buffer)``)."""
        return sum(self.buffer) / len(self.buffer) if self.buffer else self.v

    def _event(self, tr: Transition | None) -> None:
        if tr is None:
            return
        self.pending_events.append(ModelEvent(tr.t_s, "mode", tr.text, tr.fields))
        if tr.new in (BRAKE, SAFE_STATE, PARK_CHARGE):
            self.speed_pi.reset()

    # ------------------------------------------------------------------ estimates
    def _engine_state(self) -> None:
        """The engine-running latch: fired at >= 600 r/min with positive torque, stopped below 590."""
        u = self.inputs
        if u["ice_valid"] < 0.5:
            return
        n = u["ice_speed_rpm"]
        enabled = self.outputs["ice_enable"] >= 0.5
        if not enabled or n < self.stop_rpm:
            self.ice_running = False
        elif n >= self.start_rpm and u["ice_torque_nm"] > 0.0:
            self.ice_running = True

    def rotor_rpm_at(self, speed_kmh: float, gear: int) -> float:
        """Rotor speed [r/min] (motor position, gear C 1:1 to the transfer shaft) at a ground speed
        through ``gear``: the VCU's estimate of the driveline (wheel radius, final drive, eq. 3.7)."""
        ratio = self.ratios.get(gear, 0.0)
        return abs(speed_kmh) / 3.6 / self.wheel_r * self.final_drive * ratio / RAD_PER_S

    def _feedback_healthy(self) -> bool:
        u = self.inputs
        return all(u[valid] >= 0.5 and u[timeout] < 0.5 for _, valid, timeout in MESSAGE_PORTS)

    def _supervise(self, t: float) -> tuple[int, str] | None:
        """The first fault seen now: (SafeStateReason, why), or None."""
        u = self.inputs
        for name, valid, timeout in MESSAGE_PORTS:
            # a message's timeout counts once it has been received (the rig reports one for a message
            # that has not come yet too: on a bench the ECU is often on the bus before the rig); one
            # never received within first_timeout_s is a timeout of its own (AUTOSAR COM's first timeout)
            if u[timeout] >= 0.5 and self.seen_valid[name]:
                return REASON_FEEDBACK_TIMEOUT, f'message "{MESSAGES[name]}" timed out'
            if not self.seen_valid[name] and u[valid] < 0.5 and t >= self.first_timeout - 1e-9:
                return REASON_FEEDBACK_TIMEOUT, (
                    f'message "{MESSAGES[name]}" not received within {self.first_timeout:g} s of start-up'
                )
            if u[valid] >= 0.5:
                self.seen_valid[name] = True
                self.invalid_since[name] = math.inf
            elif self.seen_valid[name]:
                if math.isinf(self.invalid_since[name]):
                    self.invalid_since[name] = t
                if t - self.invalid_since[name] >= self.e2e_debounce - 1e-9:
                    return REASON_E2E_ERROR, (
                        f'message "{MESSAGES[name]}" invalid for '
                        f"{t - self.invalid_since[name]:.3f} s >= {self.e2e_debounce:g} s"
                    )
        # shift blanking: the plant's ideal (instantaneous) shift is an impact that moves the ground
        # speed and the rotor's speed at once; both checks wait plausibility_settle_s after a shift
        gear = round(u["gear"])
        if u["tcu_valid"] >= 0.5 and gear != self.gear_seen:
            self.gear_seen, self.shift_t = gear, t
        # the converter's lock-up (commanded here) is an impact of the same kind
        blanked = t - max(self.shift_t, self.lock_change_t) < self.plaus_settle
        # ground-speed jump beyond physics, between two received values
        if u["vehicle_valid"] >= 0.5:
            z = u["ground_speed_kmh"]
            if z != self.last_speed_value:
                if not math.isnan(self.last_speed_value) and t > self.last_speed_t and not blanked:
                    # over the time since the last change, at most two frames: a held value is a speed
                    # that stayed, and a jump after it a jump
                    span = min(t - self.last_speed_t, 2.0 * self.speed_frame_s)
                    rate = (z - self.last_speed_value) / span
                    if abs(rate) > self.max_rate:
                        why = (
                            f"ground speed {self.last_speed_value:.2f} -> {z:.2f} km/h: "
                            f"{rate:.0f} km/h/s beyond {self.max_rate:g} km/h/s"
                        )
                        self.last_speed_value, self.last_speed_t = z, t  # judged once
                        return REASON_IMPLAUSIBLE_SPEED, why
                self.last_speed_value, self.last_speed_t = z, t
        # the motor's speed against the ground speed through the engaged gear
        coupled = not blanked and (
            self.outputs["synchro_position"] == SYNCHRO_MOTOR
            and self.outputs["motor_clutch"] >= 0.5
            and gear != 0
            and u["mg_valid"] >= 0.5
            and u["tcu_valid"] >= 0.5
            and u["vehicle_valid"] >= 0.5
        )
        if not coupled:
            self.coupled_since = math.inf
            self.mismatch_since = math.inf
            return None
        if math.isinf(self.coupled_since):
            self.coupled_since = t
        expected = self.rotor_rpm_at(u["ground_speed_kmh"], gear)
        seen = abs(u["mg_speed_rpm"])
        tol = self.plaus_rpm + self.plaus_frac * expected
        if t - self.coupled_since >= self.plaus_settle and abs(seen - expected) > tol:
            if math.isinf(self.mismatch_since):
                self.mismatch_since = t
            if t - self.mismatch_since >= self.plaus_debounce - 1e-9:
                return REASON_IMPLAUSIBLE_SPEED, (
                    f"motor {seen:.0f} r/min vs {expected:.0f} r/min from ground speed "
                    f"{u['ground_speed_kmh']:.2f} km/h in gear {gear} (tolerance {tol:.0f})"
                )
        else:
            self.mismatch_since = math.inf
        return None

    # ------------------------------------------------------------------ control
    def _select_range(self) -> int:
        """Drive for a forward demand, Reverse for a negative one; the direction changes at standstill."""
        at_rest = abs(self.v) <= self.standstill
        if self.v_demand < 0.0 and (at_rest or self.range == RANGE_REVERSE):
            self.range = RANGE_REVERSE
        elif self.v_demand >= 0.0 and (at_rest or self.range == RANGE_DRIVE):
            self.range = RANGE_DRIVE
        return self.range

    def _speed_demand_fraction(self, dt: float) -> float:
        """Vehicle-speed PI: the acceleration demand a (0..1) in the selected direction."""
        direction = self._select_range()
        s = 1.0 if direction == RANGE_DRIVE else -1.0
        if (self.v_demand < 0.0) != (direction == RANGE_REVERSE) and self.v_demand != 0.0:
            self.speed_pi.reset()  # the demand points the other way: stop first
            return 0.0
        err = (s * self.v_demand - s * self.v) / 3.6  # [m/s]: the vehicle dynamics' unit (eq. 3.9)
        return self.speed_pi.step(err, 0.0, dt)

    def _charge_voltage(self, stop_soc: float) -> float:
        """Battery charge controller output V_c [V], -100..+100 (negative above the stop SOC: no charging);
        0 at 100 % SOC, where no generation is required (sec. 3.1.3)."""
        soc = self.inputs["soc_pct"]
        if soc >= 100.0:
            return 0.0
        return clamp(self.charge_k * (stop_soc - soc), -CONTROL_V, CONTROL_V)

    def charge_torque_cap_nm(self, engine_rpm: float) -> float:
        """Generator (rotor) torque [Nm] that draws ``charge_power_fraction`` of the engine's full-load
        power at ``engine_rpm``: P = T_rotor x 4 w_e."""
        if engine_rpm <= 0.0:
            return 0.0
        return self.charge_power_frac * self.full_load.lookup(engine_rpm) / GEAR_A_RATIO

    def _generator(self, dt: float, stop_soc: float) -> float:
        """Generator PI (sec. 3.1.5) under the charge controller's limit; rotor torque [Nm] >= 0."""
        u = self.inputs
        self.v_c = self._charge_voltage(stop_soc)
        n_e = u["ice_speed_rpm"]
        if not (self.ice_running and n_e > self.gen_enable_rpm) or self.v_c <= 0.0:
            self.gen_pi.reset()
            return 0.0
        cap_v = min(self.v_c, self.charge_torque_cap_nm(n_e) / NM_PER_V)
        self.gen_pi.hi = cap_v
        err_v = (abs(u["mg_speed_rpm"]) - GEAR_A_RATIO * self.gen_engine_rpm) * GEN_V_PER_RPM
        return self.gen_pi.step(err_v, 0.0, dt) * NM_PER_V

    def _motor(self, dt: float, demand_rpm: float, lo_nm: float, hi_nm: float) -> float:
        """Motor PI (sec. 3.1.4) in the 100/6500 V domain, output limited to lo..hi Nm."""
        demand_rpm = clamp(demand_rpm, -self.motor_max_rpm, self.motor_max_rpm)
        self.motor_pi.lo = clamp(lo_nm / NM_PER_V, -CONTROL_V, CONTROL_V)
        self.motor_pi.hi = clamp(hi_nm / NM_PER_V, self.motor_pi.lo, CONTROL_V)
        err_v = (demand_rpm - self.inputs["mg_speed_rpm"]) * MOTOR_V_PER_RPM
        return self.motor_pi.step(err_v, 0.0, dt) * NM_PER_V

    def _ice(self, dt: float, demand_rpm: float) -> float:
        """ICE speed PI (sec. 3.1.7): throttle [%] for the engine speed demand [r/min]; the error is
        converted to the unit of the thesis' gains by ``ice_error_per_rpm`` (see vcu.yaml)."""
        self.ice_demand_rpm = demand_rpm
        err = (demand_rpm - self.inputs["ice_speed_rpm"]) * self.ice_error_per_rpm
        return 100.0 * self.ice_pi.step(err, 0.0, dt)

    def _crank(self, t: float, dt: float, out: dict[str, float]) -> None:
        """The motor starts the engine through gear A (synchroniser at Generator, negative rotor torque)."""
        if t < self.crank_pause_until:
            self.motor_pi.reset()
            out.update(ice_enable=0.0)
            self.ice_pi.reset()
            return
        if math.isnan(self.crank_since):
            self.crank_since = t
        if t - self.crank_since > self.crank_timeout:
            self.crank_since = math.nan
            self.crank_pause_until = t + self.crank_retry
            self.pending_events.append(
                ModelEvent(
                    t,
                    "start",
                    f"engine did not fire within {self.crank_timeout:g} s of cranking "
                    f"(ICE_Speed {self.inputs['ice_speed_rpm']:.0f} r/min): retry in {self.crank_retry:g} s",
                    {"ice_speed_rpm": self.inputs["ice_speed_rpm"]},
                )
            )
            return
        out.update(
            ice_enable=1.0,
            synchro_position=SYNCHRO_GENERATOR,
            motor_clutch=1.0,
            mg_mode=MG_MOTOR,
            tc_lockup=1.0,
            gear_request=RANGE_NEUTRAL,
        )
        out["ice_throttle_pct"] = self._ice(dt, self.idle_rpm)
        out["mg_motor_torque_nm"] = self._motor(
            dt, -GEAR_A_RATIO * self.crank_rpm, -CONTROL_V * NM_PER_V, 0.0
        )

    def _lockup(self, t: float, drive: bool) -> None:
        """Power lock-up ("the lock-up clutch of the torque converter ... engages according to the power
        requirement at wheels", sec. 1): locked once the speed PI has asked at least
        ``lockup_accel_demand_on`` for ``lockup_delay_s`` without the speed rising by more than
        ``lockup_max_trend_kmh`` over the speed buffer (a hill or a load, not a light acceleration),
        with the turbine at ``lockup_min_engine_rpm`` or more; released below ``lockup_accel_demand_off``,
        below ``lockup_release_engine_rpm`` and outside Accelerate / Cruise (chosen, vcu.yaml). The
        rig's lock-up clutch is ideal (an impact): the speed plausibility is blanked after it."""
        u = self.inputs
        n = u["ice_speed_rpm"]
        if self.locked and not (
            drive and self.ice_running and self.a >= self.lock_off and n >= self.lock_release_rpm
        ):
            self.locked, self.lock_want_since, self.lock_change_t = False, math.inf, t
            return
        if self.locked or not (drive and self.ice_running):
            return
        turbine = u["tc_speed_ratio"] * n
        want = (
            self.a >= self.lock_on
            and abs(self.v) - abs(self.buffer_mean()) <= self.lock_trend
            and turbine >= self.lock_min_rpm
        )
        if not want:
            self.lock_want_since = math.inf
            return
        if math.isinf(self.lock_want_since):
            self.lock_want_since = t
        if t - self.lock_want_since >= self.lock_delay - 1e-9:
            self.locked, self.lock_change_t = True, t
            self.pending_events.append(
                ModelEvent(
                    t,
                    "lockup",
                    f"converter locked for power: accel demand {self.a:.2f}, engine {n:.0f} r/min, "
                    f"turbine {turbine:.0f} r/min",
                    {"accel_demand": round(self.a, 3), "ice_speed_rpm": round(n, 1)},
                )
            )

    def _drive_engine(self, dt: float, engine_fraction: float, out: dict[str, float]) -> None:
        """The engine's share: ICE enable and speed demand from its torque fraction (0..1), throttle PI;
        with the converter locked for power the engine speed is the driveline's, so the throttle is the
        torque share through the lug curve (the VCU's ``engine_full_load_*``): torque control."""
        out["ice_enable"] = 1.0
        fraction = clamp(engine_fraction, 0.0, 1.0)
        if self.locked:
            n = self.inputs["ice_speed_rpm"]
            self.ice_pi.reset()
            self.ice_demand_rpm = n
            full = max(self.full_load.lookup(n), 1.0)
            out["ice_throttle_pct"] = 100.0 * clamp(fraction * self.engine_max_torque / full, 0.0, 1.0)
            out["tc_lockup"] = 1.0
            return
        out["ice_throttle_pct"] = self._ice(dt, self.ice_demand.lookup(fraction))

    def _control(self, t: float, dt: float) -> None:
        mode = self.logic.mode
        u = self.inputs
        out: dict[str, float] = dict.fromkeys(DBC_RANGES, 0.0)
        if not all(self.seen_valid.values()):  # start-up: nothing is commanded on values never received
            self.a = self.v_c = 0.0
            for pi in (self.speed_pi, self.ice_pi, self.motor_pi, self.gen_pi):
                pi.reset()
            out.update(mode=float(mode), speed_buffer_mean_kmh=self.buffer_mean())
            if mode == SAFE_STATE:  # a message that never came (first_timeout_s): the safe state's brake
                out.update(safe_state_reason=float(self.logic.reason), brake_pct=self.safe_brake)
            self._out = out
            return
        out["gear_request"] = float(self.range)
        self.v_c = 0.0
        self.ice_demand_rpm = 0.0
        cranking = False
        if mode in (START, ACCELERATE, CRUISE):
            self.a = self._speed_demand_fraction(dt)
            out["gear_request"] = float(self.range)
        else:
            self.a = 0.0
            self.speed_pi.reset()
        # the motor drives from the battery above the thesis' 30 % plus a reserve (charge sustaining);
        # below it a is a fraction of the engine's torque alone
        soc_ok = u["soc_pct"] > self.settings.start_soc_pct + self.motor_reserve
        m_avail = clamp(u["mg_torque_available_nm"], 0.0, CONTROL_V * NM_PER_V) if soc_ok else 0.0
        total = self.a * (self.engine_max_torque + m_avail)
        rotor_demand = self.rotor_rpm_at(self.v_demand, round(u["gear"]))
        self._lockup(t, mode in (ACCELERATE, CRUISE))
        if mode == START:
            if self.ice_running:  # "... and ICE runs the vehicle"
                self._drive_engine(dt, self.a, out)
            elif (
                soc_ok
            ):  # "the motor ... generates required torque to the wheel by using power from the battery"
                out.update(synchro_position=SYNCHRO_MOTOR, motor_clutch=1.0, mg_mode=MG_MOTOR)
                out["mg_motor_torque_nm"] = self._motor(dt, rotor_demand, 0.0, self.a * m_avail)
            else:  # "the motor gives an initial push to start the ICE" (at standstill, or rolling)
                self._crank(t, dt, out)
                cranking = True
        elif mode in (ACCELERATE, CRUISE) and not self.ice_running:
            # the engine is needed and does not run: the motor starts it through gear A, the tractor
            # coasting in its gear on the open converter meanwhile (a flying start; chosen: the plant's
            # lock-up clutch is an ideal impact, a bump start through it jolts the ground speed beyond
            # plausibility, and Neutral would make the TCU shift down and up again)
            self._crank(t, dt, out)
            out.update(tc_lockup=0.0, gear_request=float(self.range))
            cranking = True
        elif mode == ACCELERATE:
            share = self.split.lookup(self.a) if soc_ok else 1.0  # no assist: the engine's alone
            self._drive_engine(dt, share * total / self.engine_max_torque, out)
            motor_cap = (1.0 - share) * total if soc_ok else 0.0
            out.update(synchro_position=SYNCHRO_MOTOR, motor_clutch=1.0, mg_mode=MG_MOTOR)
            out["mg_motor_torque_nm"] = self._motor(dt, rotor_demand, 0.0, motor_cap)
        elif mode == CRUISE:
            self._drive_engine(dt, self.a, out)
            if self.lockup_cruise and self.ice_running:
                out["tc_lockup"] = 1.0
            soc = u["soc_pct"]
            self.v_c = self._charge_voltage(self.cruise_stop_soc)
            if soc >= self.cruise_stop_soc:
                self.charging_cruise = False
            elif soc < self.cruise_stop_soc - self.charge_hyst:
                self.charging_cruise = True
            if self.charging_cruise and self.a <= self.charge_max_a and not self.locked:
                # "a maximum of 20 % power is drawn from the engine when low power is required at the wheel"
                out.update(synchro_position=SYNCHRO_GENERATOR, motor_clutch=1.0, mg_mode=MG_GENERATOR)
                out["mg_gen_torque_nm"] = self._generator(dt, self.cruise_stop_soc)
        elif mode == BRAKE:  # power sources: the motor off, the engine kept at idle; the master cylinder
            out["brake_pct"] = self.brake_pedal
            out["gear_request"] = RANGE_NEUTRAL
            if self.ice_running:
                out["ice_enable"] = 1.0
                out["ice_throttle_pct"] = self._ice(dt, self.idle_rpm)
        elif mode == PARK_CHARGE:
            out["brake_pct"] = self.park_brake
            out["gear_request"] = RANGE_NEUTRAL
            soc = u["soc_pct"]
            self.v_c = self._charge_voltage(self.park_stop_soc)
            if soc < self.settings.start_soc_pct:
                self.charging_park = True
            elif soc >= self.park_stop_soc:
                self.charging_park = False
            if not self.ice_running:  # "ICE left turn on": started by the motor if it is not running
                self._crank(t, dt, out)
                cranking = True
            else:
                out["ice_enable"] = 1.0
                out["ice_throttle_pct"] = self._ice(dt, self.park_rpm)
                if self.charging_park:
                    out.update(synchro_position=SYNCHRO_GENERATOR, motor_clutch=1.0, mg_mode=MG_GENERATOR)
                    out["mg_gen_torque_nm"] = self._generator(dt, self.park_stop_soc)
        else:  # SafeState: no torque, fuel cut, driveline open, a controlled stop on the service brakes
            out["brake_pct"] = self.safe_brake
            out["gear_request"] = RANGE_NEUTRAL
        if not cranking:
            self.crank_since = math.nan
        if out["ice_enable"] < 0.5:
            self.ice_pi.reset()
            out["ice_throttle_pct"] = 0.0
        else:
            out["ice_speed_demand_rpm"] = self.ice_demand_rpm
        if out["mg_mode"] != MG_MOTOR:
            self.motor_pi.reset()
            out["mg_motor_torque_nm"] = 0.0
        if out["mg_mode"] != MG_GENERATOR:
            self.gen_pi.reset()
            out["mg_gen_torque_nm"] = 0.0
        out["mode"] = float(self.logic.mode)
        out["safe_state_reason"] = float(self.logic.reason)
        out["speed_buffer_mean_kmh"] = self.buffer_mean()
        self._out = out

    def _publish(self) -> None:
        o = self.outputs
        for key, (lo, hi) in DBC_RANGES.items():
            o[key] = float(clamp(self._out[key], lo, hi))
        o["accel_demand"] = self.a
        o["charge_voltage_v"] = self.v_c
        o["ice_running"] = float(self.ice_running)
        o["speed_filtered_kmh"] = self.v


__all__ = ["MODE_NAMES", "TractorVCU"]
