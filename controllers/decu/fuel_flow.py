"""DECU fuel-flow loop for the AGT-1500 EMFS.

power lever angle (PLA) -> demanded flow (schedule, rate-limited) -> FMS command voltage:
feed-forward through the plant's DC gain plus a PI on the measured flow, with clamping
anti-windup at the command range. Cutoff solenoid closed while no run is requested.

Fault handling: measured-flow feedback lost -> fault 5, open loop on the feed-forward with the
integrator frozen; PLA lost -> fault 7, demand held at the idle flow.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from controllers.blocks import PI, SlewLimiter, Table1D
from rig.model import Model, Port

FAULT_NONE = 0
FAULT_FUEL_FLOW_FEEDBACK_LOST = 5
FAULT_PLA_LOST = 7
MODE_INIT, MODE_RUN, MODE_SAFE, MODE_SHUTDOWN = 0, 1, 2, 3


class FuelFlowController(Model):
    """PLA-scheduled fuel-flow PI loop; see the module docstring."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "pla_deg": Port("deg", 0.0, "power lever angle"),
        "pla_valid": Port("-", 1.0, "1 while the PLA message arrives in time and passes E2E"),
        "run_request": Port("-", 0.0, "1 requests the engine to run (fuel on)"),
        "flow_pph": Port("PPH", 0.0, "measured fuel flow"),
        "flow_valid": Port("-", 1.0, "1 while the flow message arrives in time and passes E2E"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "command_v": Port("V", 0.0, "FMS command voltage"),
        "cutoff": Port("-", 1.0, "cutoff solenoid: 1 = closed (fuel cut)"),
        "demand_pph": Port("PPH", 0.0, "rate-limited demanded flow"),
        "mode": Port("-", MODE_INIT, "0 init, 1 run, 2 safe state, 3 shutdown"),
        "fault": Port("-", FAULT_NONE, "fault code (see dbc DECU_FaultCode)"),
        "on_target": Port("-", 0.0, "1 when |demand - flow| is within flow_tolerance_pph"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("fuel_flow.yaml")

    def reset(self) -> None:
        p = self.params
        xs = p.vector("pla_schedule_deg")
        self._schedule = Table1D("pla_schedule_deg", xs, p.vector("pla_schedule_pph", length=len(xs)), p.origin)
        self._demand = SlewLimiter(p.number("demand_rate_pph_per_s", minimum=0.0))
        self._ff = 1.0 / (p.number("plant_dc_gain", minimum=1e-9) * p.number("pph_per_volt", minimum=1e-9))
        # forward Euler: the command uses the integral of the previous steps
        self._pi = PI(p.number("kp_v_per_pph", minimum=0.0), p.number("ki_v_per_pph_s", minimum=0.0),
                      p.number("command_min_v"), p.number("command_max_v"), form="forward")
        self._tol = p.number("flow_tolerance_pph", minimum=0.0)
        self.outputs.update({k: port.default for k, port in self.OUTPUTS.items()})

    @property
    def integral_v(self) -> float:
        """The PI's integral [V]."""
        return self._pi.integral

    @property
    def demand_pph(self) -> float:
        """The rate-limited demanded flow [PPH]."""
        return self._demand.value

    def step(self, t: float, dt: float) -> None:
        u = self.inputs
        y = self.outputs
        if u["run_request"] < 0.5:
            self._pi.reset()
            self._demand.reset()
            y.update(command_v=self._pi.lo, cutoff=1.0, demand_pph=0.0, mode=MODE_SHUTDOWN,
                     fault=FAULT_NONE, on_target=0.0)
            return
        fault = FAULT_NONE
        if u["pla_valid"] >= 0.5:
            target = self._schedule.lookup(u["pla_deg"])
        else:
            target = self._schedule.ys[0]
            fault = FAULT_PLA_LOST
        demand = self._demand.step(target, dt)
        ff = demand * self._ff
        if u["flow_valid"] >= 0.5:
            error = demand - u["flow_pph"]
            command = self._pi.step(error, ff, dt)  # clamping anti-windup at the command range
            on_target = 1.0 if abs(error) <= self._tol else 0.0
        else:
            fault = FAULT_FUEL_FLOW_FEEDBACK_LOST
            command = self._pi.hold(ff)  # open loop on the feed-forward, integrator frozen
            on_target = 0.0
        y.update(command_v=command, cutoff=0.0, demand_pph=demand,
                 mode=MODE_RUN, fault=fault, on_target=on_target)

    def states(self) -> dict[str, float]:
        return {"integral_v": self.integral_v, "demand_pph": self.demand_pph}
