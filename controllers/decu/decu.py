"""The DECU of the AGT-1500 EMFS (seed 003): fuel-flow loop + IGV and PTS position loops.

Parameters: ``decu.yaml`` (position loops, safe state) and ``fuel_flow.yaml`` (the fuel loop;
override its values from a rig config as ``fuel.<name>``).

One node, as one ECU: it reads the power lever angle, the measured fuel flow and the two LVDT
positions from the bus, and writes the FMS command, the cutoff solenoid, the IGV/PTS solenoid
voltages and its status (mode, fault code, demanded flow). In the safe state (see
``controllers/decu/actuators.py``) the actuators retract open loop and the fuel demand drops to
its minimum (the schedule's idle flow); the fault stays latched until the run request drops.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

from controllers.decu.actuators import (
    FAULT_E2E,
    FAULT_IGV_FEEDBACK_LOST,
    FAULT_IGV_OUT_OF_RANGE,
    FAULT_PTS_OUT_OF_RANGE,
    PositionLoop,
)
from controllers.decu.fuel_flow import MODE_RUN, MODE_SAFE, MODE_SHUTDOWN, FuelFlowController
from rig.model import Model, Params, Port


class DECU(Model):
    """Fuel flow + IGV/PTS position control with the safe state; parameters in decu.yaml."""

    INPUTS: ClassVar[dict[str, Port]] = {
        **FuelFlowController.INPUTS,
        "igv_position_mm": Port("mm", 0.0, "IGV LVDT position"),
        "pts_position_mm": Port("mm", 0.0, "PTS LVDT position"),
        "positions_valid": Port("-", 1.0, "1 while the position message arrives in time and passes E2E"),
        "positions_e2e": Port("-", 0.0, "last E2E status code of the position message"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        **FuelFlowController.OUTPUTS,
        "igv_voltage_v": Port("V", 0.0, "IGV proportional solenoid voltage"),
        "pts_voltage_v": Port("V", 0.0, "PTS proportional solenoid voltage"),
        "igv_demand_mm": Port("mm", 0.0, "IGV position demand"),
        "pts_demand_mm": Port("mm", 0.0, "PTS position demand"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("decu.yaml")

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        fuel_overrides: dict[str, Any] = {}
        if isinstance(params, Mapping) and not isinstance(params, Params):
            own = {k: v for k, v in params.items() if not str(k).startswith("fuel.")}
            fuel_overrides = {str(k)[5:]: v for k, v in params.items() if str(k).startswith("fuel.")}
            params = own
        resolved = self.resolve_params(params)
        self.fuel = FuelFlowController(fuel_overrides or None)  # fuel_flow.yaml, "fuel." overrides
        self.igv = PositionLoop.from_params(resolved, "igv")
        self.pts = PositionLoop.from_params(resolved, "pts")
        self._e2e_codes = {int(c) for c in resolved.vector("e2e_error_codes")}
        self._seen_positions = False
        super().__init__(resolved)

    def reset(self) -> None:
        self.fuel.reset()
        self.igv.reset()
        self.pts.reset()
        self.fault = 0
        self._seen_positions = False
        self.outputs.update({k: p.default for k, p in self.OUTPUTS.items()})

    def _check(self) -> int:
        """The fault that sends the DECU to the safe state now, or 0."""
        u = self.inputs
        if u["positions_valid"] >= 0.5:
            self._seen_positions = True
            if not self.igv.in_range(u["igv_position_mm"]):
                return FAULT_IGV_OUT_OF_RANGE
            if not self.pts.in_range(u["pts_position_mm"]):
                return FAULT_PTS_OUT_OF_RANGE
            return 0
        if not self._seen_positions:
            return 0  # not received yet at start-up: wait, actuators at null
        if round(u["positions_e2e"]) in self._e2e_codes:
            return FAULT_E2E
        return FAULT_IGV_FEEDBACK_LOST  # one message carries both positions: both are lost

    def step(self, t: float, dt: float) -> None:
        u, y = self.inputs, self.outputs
        fuel = self.fuel
        if u["run_request"] < 0.5:
            self.reset()
            fuel.inputs.update({k: u[k] for k in fuel.INPUTS})
            fuel.step(t, dt)
            y.update(fuel.outputs)
            y.update(igv_voltage_v=self.igv.null_v, pts_voltage_v=self.pts.null_v,
                     igv_demand_mm=u["igv_position_mm"], pts_demand_mm=u["pts_position_mm"], mode=MODE_SHUTDOWN)
            return
        if not self.fault:
            self.fault = self._check()
        fuel.inputs.update({k: u[k] for k in fuel.INPUTS})
        if self.fault:
            fuel.inputs["pla_deg"] = 0.0  # fuel to its minimum: the schedule's idle flow
            fuel.inputs["pla_valid"] = 1.0
        fuel.step(t, dt)
        y.update(fuel.outputs)
        if self.fault:
            y.update(igv_voltage_v=self.igv.safe_voltage(), pts_voltage_v=self.pts.safe_voltage(),
                     igv_demand_mm=0.0, pts_demand_mm=0.0, mode=MODE_SAFE, fault=self.fault)
            return
        pla = u["pla_deg"] if u["pla_valid"] >= 0.5 else 0.0
        if u["positions_valid"] >= 0.5:
            y["igv_voltage_v"] = self.igv.control(pla, u["igv_position_mm"], dt)
            y["pts_voltage_v"] = self.pts.control(pla, u["pts_position_mm"], dt)
        else:  # before the first position frame: hold at null
            y["igv_voltage_v"], y["pts_voltage_v"] = self.igv.null_v, self.pts.null_v
        y["igv_demand_mm"] = self.igv.demand_mm if self.igv.demand_mm is not None else u["igv_position_mm"]
        y["pts_demand_mm"] = self.pts.demand_mm if self.pts.demand_mm is not None else u["pts_position_mm"]
        y["mode"] = MODE_RUN if y["mode"] != MODE_SHUTDOWN else y["mode"]

    def states(self) -> dict[str, float]:
        return {**self.fuel.states(), "igv_integral_v": self.igv.integral_v,
                "pts_integral_v": self.pts.integral_v, "fault_latched": float(self.fault)}
