"""The whole AGT-1500 EMFS plant of seed 003 (Fig 14): IGV and PTS servos, fuel metering, supply.

One node, as on the test rig (Figs 15-16): the pump and its 9 bar regulator feed the IGV and PTS
electro-hydraulic servo actuators (``servo.py``, eqs 1-34) and the fuel metering system
(``fuel_metering.py``, eq 35); the rig's sensors (``sensors.py``) measure positions, supply
pressure and pump speed as the DAQ does.

Coupling: the two servos and the supply line advance together in one compiled loop in steps of
``coupling_step_s`` (0.1 ms): the servos see the supply pressure of the step's start, the supply
sees the flow both servos drew (explicit coupling, one coupling step of lag; the supply line's
own time constant is ~20 ms). Each advances at its own substep (1e-5 s: the paper's ODE3 step).
The metering valve draws its flow from the same supply (``metering_flow_lpm_per_pph``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from plant_models.emfs import servo, supply
from plant_models.emfs.fuel_metering import FuelMeteringSystem
from plant_models.emfs.sensors import Sensors
from plant_models.emfs.servo import ServoSubsystem
from plant_models.emfs.supply import Supply
from plant_models.integrators import kernel
from rig.errors import ConfigError
from rig.model import Model, Params, Port, split_component_overrides

COMPONENTS = ("igv", "pts", "fuel", "supply", "sensors")


@kernel
def couple_servos(t: float, dt: float, hc: float, extra_flow_lpm: float,
                  xi: Any, ui: Any, pi: Any, wi: Any, hi: float, yi: Any,
                  xp: Any, up: Any, pp: Any, wp: Any, hp: float, yp: Any,
                  xs: Any, us: Any, ps: Any, ws: Any, hs: float, ys: Any) -> float:  # pragma: no cover - compiled
    """IGV, PTS and supply over dt in coupling steps of hc; outputs left in yi, yp, ys."""
    n = max(1, round(dt / hc))
    ni = max(1, round(hc / hi))
    np_ = max(1, round(hc / hp))
    ns = max(1, round(hc / hs))
    for _ in range(n):
        p_bar = xs[supply.X_P] / supply.PA_PER_BAR
        ui[servo.U_SUPPLY_PRESSURE_BAR] = p_bar
        up[servo.U_SUPPLY_PRESSURE_BAR] = p_bar
        servo.advance(t, xi, ui, pi, hc / ni, ni, wi)
        servo.advance(t, xp, up, pp, hc / np_, np_, wp)
        servo.outputs(t + hc, xi, ui, pi, yi)
        servo.outputs(t + hc, xp, up, pp, yp)
        us[supply.U_LOAD_FLOW] = max(yi[servo.Y_SUPPLY_FLOW_LPM], 0.0) + max(yp[servo.Y_SUPPLY_FLOW_LPM], 0.0) + extra_flow_lpm
        supply.advance(t, xs, us, ps, hc / ns, ns, ws)
        t += hc
    supply.outputs(t, xs, us, ps, ys)
    return t


def split_overrides(params: Mapping[str, Any], origin: str) -> dict[str, dict[str, Any]]:
    """Per-component overrides (see :func:`rig.model.split_component_overrides`)."""
    return split_component_overrides(params, COMPONENTS, origin)


class EMFSPlant(Model):
    """IGV + PTS servo actuators, fuel metering, supply and sensors; ports are the DBC's signals."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "igv_voltage_v": Port("V", 5.5, "IGV proportional solenoid voltage (DECU_ActuatorCmd)"),
        "pts_voltage_v": Port("V", 3.3, "PTS proportional solenoid voltage"),
        "fuel_command_v": Port("V", 0.0, "FMS command voltage (DECU_FuelCmd)"),
        "cutoff": Port("-", 0.0, "cutoff solenoid"),
        "backup": Port("-", 0.0, "backup-flow solenoid"),
        "pump_speed_setpoint_rpm": Port("r/min", 3000.0, "pump drive set-point (bench operator)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "igv_position_mm": Port("mm", 0.0, "IGV LVDT"),
        "pts_position_mm": Port("mm", 0.0, "PTS LVDT"),
        "igv_spool_mm": Port("mm", 0.0, "IGV valve spool position (true)"),
        "pts_spool_mm": Port("mm", 0.0, "PTS valve spool position (true)"),
        "flow_pph": Port("PPH", 0.0, "fuel flow to the engine"),
        "flow_v": Port("V", 0.0, "FMS flow voltage"),
        "valve_pct": Port("%", 0.0, "metering valve LVDT"),
        "supply_pressure_bar": Port("bar", 0.0, "supply pressure transducer"),
        "pump_speed_rpm": Port("r/min", 0.0, "pump speed from the pickup"),
        "igv_true_mm": Port("mm", 0.0, "IGV actuator position (true)"),
        "pts_true_mm": Port("mm", 0.0, "PTS actuator position (true)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("emfs.yaml")

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        sub = (split_overrides(params, "EMFSPlant") if isinstance(params, Mapping) and not isinstance(params, Params)
               else {c: {} for c in (*COMPONENTS, "self")})
        resolved = self.resolve_params(sub["self"] or (params if not isinstance(params, Mapping) else None))
        self.igv = ServoSubsystem.igv(sub["igv"] or None)
        self.pts = ServoSubsystem.pts(sub["pts"] or None)
        self.fuel = FuelMeteringSystem(sub["fuel"] or None)
        self.supply = Supply(sub["supply"] or None)
        self.sensors = Sensors(sub["sensors"] or None)
        self.hc = resolved.number("coupling_step_s", minimum=1e-6, maximum=1e-3)
        self.metering_lpm_per_pph = resolved.number("metering_flow_lpm_per_pph", minimum=0.0)
        for name, h in (("igv", self.igv.h), ("pts", self.pts.h), ("supply", self.supply.h)):
            if h > self.hc * (1 + 1e-9):
                raise ConfigError(f"{resolved.origin}: {name} substep {h:g} s must not exceed the coupling step {self.hc:g} s.")
        super().__init__(resolved)

    def reset(self) -> None:
        for m in (self.igv, self.pts, self.fuel, self.supply, self.sensors):
            m.reset()
        self.supply.x[supply.X_SPEED] = self.inputs["pump_speed_setpoint_rpm"]  # the rig starts pumped up
        self.supply.x[supply.X_P] = self.params.number("initial_supply_pressure_bar", minimum=0.0) * supply.PA_PER_BAR
        self._t = 0.0
        self._publish()

    def _publish(self) -> None:
        sens, y = self.sensors, self.outputs
        ig, pt = self.igv.y, self.pts.y
        sens.inputs.update(
            igv_position_mm=float(ig[servo.Y_ACTUATOR_POSITION_MM]),
            pts_position_mm=float(pt[servo.Y_ACTUATOR_POSITION_MM]),
            valve_position_pct=self.fuel.outputs["valve_pct"],
            supply_pressure_bar=float(self.supply.y[supply.Y_PRESSURE_BAR]),
            pump_speed_rpm=float(self.supply.y[supply.Y_SPEED_RPM]),
        )
        y["igv_true_mm"] = float(ig[servo.Y_ACTUATOR_POSITION_MM])
        y["pts_true_mm"] = float(pt[servo.Y_ACTUATOR_POSITION_MM])
        y["igv_spool_mm"] = float(ig[servo.Y_SPOOL_POSITION_MM])
        y["pts_spool_mm"] = float(pt[servo.Y_SPOOL_POSITION_MM])
        y["flow_pph"] = self.fuel.outputs["flow_pph"]
        y["flow_v"] = self.fuel.outputs["flow_v"]

    def step(self, t: float, dt: float) -> None:
        u = self.inputs
        ig, pt, sp = self.igv, self.pts, self.supply
        ig.u[servo.U_SOLENOID_VOLTAGE_V] = u["igv_voltage_v"]
        pt.u[servo.U_SOLENOID_VOLTAGE_V] = u["pts_voltage_v"]
        sp.u[supply.U_SPEED_SET] = u["pump_speed_setpoint_rpm"]
        self.fuel.inputs.update(command_v=u["fuel_command_v"], cutoff=u["cutoff"], backup=u["backup"])
        self.fuel.step(t, dt)
        extra = self.fuel.outputs["flow_pph"] * self.metering_lpm_per_pph
        self._t = couple_servos(t, dt, self.hc, extra,
                                ig.x, ig.u, ig.p, ig.w, ig.h, ig.y,
                                pt.x, pt.u, pt.p, pt.w, pt.h, pt.y,
                                sp.x, sp.u, sp.p, sp.w, sp.h, sp.y)
        self._publish()
        self.sensors.step(t, dt)
        s = self.sensors.outputs
        y = self.outputs
        y["igv_position_mm"] = s["igv_position_mm"]
        y["pts_position_mm"] = s["pts_position_mm"]
        y["valve_pct"] = s["valve_position_pct"]
        y["supply_pressure_bar"] = s["supply_pressure_bar"]
        y["pump_speed_rpm"] = s["pump_speed_rpm"]

    def states(self) -> dict[str, float]:
        return {
            "igv_core_mm": float(self.igv.y[servo.Y_CORE_POSITION_MM]),
            "pts_core_mm": float(self.pts.y[servo.Y_CORE_POSITION_MM]),
            "supply_pressure_true_bar": float(self.supply.y[supply.Y_PRESSURE_BAR]),
            "pump_speed_true_rpm": float(self.supply.y[supply.Y_SPEED_RPM]),
            **{f"fms_{k}": v for k, v in self.fuel.states().items()},
        }


__all__ = ["EMFSPlant", "couple_servos", "np"]
