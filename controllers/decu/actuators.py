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

from controllers.decu.fuel_flow import interp
from rig.model import Params

FAULT_IGV_FEEDBACK_LOST = 1
FAULT_PTS_FEEDBACK_LOST = 2
FAULT_IGV_OUT_OF_RANGE = 3
FAULT_PTS_OUT_OF_RANGE = 4
FAULT_E2E = 6


@dataclass
class PositionLoop:
    """One actuator's PI loop; all values in V, mm and s."""

    name: str
    null_v: float
    kp: float
    ki: float
    v_min: float
    v_max: float
    stroke_mm: float
    range_tol_mm: float
    rate_mm_s: float
    safe_offset_v: float
    integrate_within_mm: float
    schedule_deg: list[float]
    schedule_mm: list[float]
    integral_v: float = 0.0
    demand_mm: float | None = None

    @classmethod
    def from_params(cls, params: Params, prefix: str) -> PositionLoop:
        n = params.number
        xs = params.vector(f"{prefix}_schedule_pla_deg")
        return cls(
            name=prefix.upper(),
            null_v=n(f"{prefix}_null_voltage_v", minimum=0.0, maximum=12.0),
            kp=n(f"{prefix}_kp_v_per_mm", minimum=0.0),
            ki=n(f"{prefix}_ki_v_per_mm_s", minimum=0.0),
            v_min=n("solenoid_min_v", minimum=0.0),
            v_max=n("solenoid_max_v", maximum=12.0),
            stroke_mm=n(f"{prefix}_stroke_mm", minimum=1e-3),
            range_tol_mm=n("position_range_tolerance_mm", minimum=0.0),
            rate_mm_s=n(f"{prefix}_demand_rate_mm_per_s", minimum=0.0),
            safe_offset_v=n("safe_retract_offset_v", minimum=0.0),
            integrate_within_mm=n("integrate_within_mm", minimum=0.0),
            schedule_deg=xs,
            schedule_mm=params.vector(f"{prefix}_schedule_position_mm", length=len(xs)),
        )

    def in_range(self, position_mm: float) -> bool:
        return -self.range_tol_mm <= position_mm <= self.stroke_mm + self.range_tol_mm

    def control(self, pla_deg: float, position_mm: float, dt: float) -> float:
        """Closed-loop solenoid voltage for this PLA and measured position."""
        target = interp(pla_deg, self.schedule_deg, self.schedule_mm)
        if self.demand_mm is None:
            self.demand_mm = position_mm  # start from where the actuator is: no jump
        step = self.rate_mm_s * dt
        self.demand_mm += min(step, max(-step, target - self.demand_mm))
        e = self.demand_mm - position_mm
        v = self.null_v + self.kp * e + self.integral_v
        # integrate near the target only (integrator separation) and never against a limit
        if abs(e) <= self.integrate_within_mm and (v < self.v_max or e < 0.0) and (v > self.v_min or e > 0.0):
            self.integral_v += self.ki * e * dt
        return min(self.v_max, max(self.v_min, v))

    def safe_voltage(self) -> float:
        """Open-loop retraction to the end stop."""
        return max(self.v_min, self.null_v - self.safe_offset_v)

    def reset(self) -> None:
        self.integral_v = 0.0
        self.demand_mm = None
