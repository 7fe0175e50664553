"""DECU position loops of the IGV and PTS servo actuators (seed 003 sections III-VI).

Each actuator is an integrating servo: above its null voltage it extends, below it retracts, at a
rate that grows with the offset. The loop is a PI around the null voltage:

    v = v_null + k_p e + i,   e = demand - measured position,   v clamped to [v_min, v_max],

with clamping anti-windup (the integrator holds while the command sits on a limit in the direction
of the error), integrator separation (it integrates only within ``integrate_within_mm`` of the
demand, so the ramp of a large step winds nothing up) and a rate limit on the demand, which comes from a power-lever-angle schedule.
The null voltage is the feed-forward; the integrator takes up null drift and loads.

Safe state (latched until the run request drops): on loss of position feedback (the message timed
out or failed E2E) or a position outside its plausible range, both actuators are driven open loop
to the retracted end stop (v_null - safe_offset, reachable without feedback) and the fault code
says why (DBC DECU_FaultCode: 1/2 feedback lost, 3/4 out of range, 6 E2E error).
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.blocks import PI, SlewLimiter, Table1D
from rig.model import Params

FAULT_IGV_FEEDBACK_LOST = 1
FAULT_PTS_FEEDBACK_LOST = 2
FAULT_IGV_OUT_OF_RANGE = 3
FAULT_PTS_OUT_OF_RANGE = 4
FAULT_E2E = 6


@dataclass
class PositionLoop:
    """One actuator's position loop; all values in V, mm and s.

    ``schedule``: PLA [deg] -> position target [mm]; ``demand``: the target, rate-limited [mm/s];
    ``pi``: solenoid voltage [V] for the position error [mm], feed-forward the null voltage, forward
    Euler, separation band ``integrate_within_mm``.
    """

    name: str
    null_v: float
    stroke_mm: float
    range_tol_mm: float
    safe_offset_v: float
    schedule: Table1D
    demand: SlewLimiter
    pi: PI
    engaged: bool = False  # the demand starts from the measured position on the first control step

    @classmethod
    def from_params(cls, params: Params, prefix: str) -> PositionLoop:
        n = params.number
        xs = params.vector(f"{prefix}_schedule_pla_deg")
        ys = params.vector(f"{prefix}_schedule_position_mm", length=len(xs))
        return cls(
            name=prefix.upper(),
            null_v=n(f"{prefix}_null_voltage_v", minimum=0.0, maximum=12.0),
            stroke_mm=n(f"{prefix}_stroke_mm", minimum=1e-3),
            range_tol_mm=n("position_range_tolerance_mm", minimum=0.0),
            safe_offset_v=n("safe_retract_offset_v", minimum=0.0),
            schedule=Table1D(f"{prefix}_schedule_pla_deg", xs, ys, params.origin),
            demand=SlewLimiter(n(f"{prefix}_demand_rate_mm_per_s", minimum=0.0)),
            pi=PI(n(f"{prefix}_kp_v_per_mm", minimum=0.0), n(f"{prefix}_ki_v_per_mm_s", minimum=0.0),
                  n("solenoid_min_v", minimum=0.0), n("solenoid_max_v", maximum=12.0),
                  band=n("integrate_within_mm", minimum=0.0), form="forward"),
        )

    @property
    def integral_v(self) -> float:
        """The PI's integral [V]: the null drift and load it has taken up."""
        return self.pi.integral

    @property
    def demand_mm(self) -> float | None:
        """The rate-limited position demand [mm], None before the first control step."""
        return self.demand.value if self.engaged else None

    def in_range(self, position_mm: float) -> bool:
        return -self.range_tol_mm <= position_mm <= self.stroke_mm + self.range_tol_mm

    def control(self, pla_deg: float, position_mm: float, dt: float) -> float:
        """Closed-loop solenoid voltage for this PLA and measured position."""
        target = self.schedule.lookup(pla_deg)
        if not self.engaged:
            self.demand.reset(position_mm)  # start from where the actuator is: no jump
            self.engaged = True
        e = self.demand.step(target, dt) - position_mm
        # integrates near the target only (integrator separation) and never against a limit
        return self.pi.step(e, self.null_v, dt)

    def safe_voltage(self) -> float:
        """Open-loop retraction to the end stop."""
        return max(self.pi.lo, self.null_v - self.safe_offset_v)

    def reset(self) -> None:
        self.pi.reset()
        self.demand.reset()
        self.engaged = False
