"""The EMFS test rig's sensors as the DAQ measures them (seed 003 V.B-V.C).

- LVDT position (IGV, PTS, metering valve) and pressure transducers: the true value plus white
  noise, quantised by the converter and clipped to the range.
- Pump speed pickup: 29 pulses per revolution (V.C); the DAQ counts pulses over a gate time, so
  the measured speed steps in 60 / (29 T_gate) r/min. Seeing every pulse needs a sampling rate of
  at least 29 n_max / 60 (2175 Hz at 4500 r/min: the paper's "2.1 kHz").

Noise is drawn from a seeded generator so runs repeat exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from rig.model import Model, Params, Port

PULSES_PER_REV = 29  # seed 003 V.C


def min_sampling_hz(pulses_per_rev: int, max_speed_rpm: float) -> float:
    """Lowest DAQ sampling rate [Hz] that sees every pickup pulse."""
    return pulses_per_rev * max_speed_rpm / 60.0


class NormalStream:
    """Standard normal draws from a seeded generator, fetched a block at a time (one numpy call
    per 4096 draws instead of one per sample)."""

    def __init__(self, seed: int, block: int = 4096) -> None:
        self._rng = np.random.default_rng(seed)
        self._block = block
        self._buf: list[float] = []

    def next(self) -> float:
        if not self._buf:
            self._buf = self._rng.standard_normal(self._block).tolist()
        return self._buf.pop()


def measure(value: float, noise_sd: float, resolution: float, lo: float, hi: float,
            rng: NormalStream) -> float:
    """value + N(0, noise_sd), quantised to ``resolution`` (0: none), clipped to [lo, hi]."""
    v = value + (noise_sd * rng.next() if noise_sd > 0.0 else 0.0)
    if resolution > 0.0:
        v = round(v / resolution) * resolution
    return min(max(v, lo), hi)


class Sensors(Model):
    """IGV/PTS/metering-valve LVDTs, supply pressure transducer and the pump speed pickup."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "igv_position_mm": Port("mm", 0.0, "true IGV actuator position"),
        "pts_position_mm": Port("mm", 0.0, "true PTS actuator position"),
        "valve_position_pct": Port("%", 0.0, "true metering valve position"),
        "supply_pressure_bar": Port("bar", 0.0, "true supply pressure"),
        "pump_speed_rpm": Port("r/min", 0.0, "true pump speed"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "igv_position_mm": Port("mm", 0.0, "IGV LVDT"),
        "pts_position_mm": Port("mm", 0.0, "PTS LVDT"),
        "valve_position_pct": Port("%", 0.0, "metering valve LVDT"),
        "supply_pressure_bar": Port("bar", 0.0, "supply pressure transducer"),
        "pump_speed_rpm": Port("r/min", 0.0, "pump speed from the pickup pulse count"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("sensors.yaml")

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        resolved = self.resolve_params(params)
        n = resolved.number
        self._lvdt = (n("lvdt_noise_mm", minimum=0.0), n("lvdt_resolution_mm", minimum=0.0),
                      n("lvdt_range_mm", minimum=0.0))
        self._valve = (n("valve_lvdt_noise_pct", minimum=0.0), n("valve_lvdt_resolution_pct", minimum=0.0))
        self._press = (n("pressure_noise_bar", minimum=0.0), n("pressure_resolution_bar", minimum=0.0),
                       n("pressure_range_bar", minimum=0.0))
        self._ppr = int(n("pickup_pulses_per_rev", minimum=1.0))
        self._gate = n("pickup_gate_s", minimum=1e-4)
        self._seed = int(n("noise_seed", minimum=0.0))
        super().__init__(resolved)

    def reset(self) -> None:
        self._rng = NormalStream(self._seed)
        self._phase = 0.0  # pickup pulses since start (fractional)
        self._count_start = 0
        self._gate_t = 0.0
        self._speed = 0.0

    def step(self, t: float, dt: float) -> None:
        u, y, rng = self.inputs, self.outputs, self._rng
        nz, res, rng_mm = self._lvdt
        y["igv_position_mm"] = measure(u["igv_position_mm"], nz, res, 0.0, rng_mm, rng)
        y["pts_position_mm"] = measure(u["pts_position_mm"], nz, res, 0.0, rng_mm, rng)
        vn, vr = self._valve
        y["valve_position_pct"] = measure(u["valve_position_pct"], vn, vr, 0.0, 100.0, rng)
        pn, pr, prange = self._press
        y["supply_pressure_bar"] = measure(u["supply_pressure_bar"], pn, pr, 0.0, prange, rng)
        # pickup: whole pulses counted over each gate time
        self._phase += max(u["pump_speed_rpm"], 0.0) / 60.0 * self._ppr * dt
        self._gate_t += dt
        if self._gate_t >= self._gate - 1e-12:
            pulses = math.floor(self._phase) - self._count_start
            self._count_start += pulses
            self._speed = pulses * 60.0 / (self._ppr * self._gate_t)
            self._gate_t = 0.0
        y["pump_speed_rpm"] = self._speed

    def states(self) -> dict[str, float]:
        return {"pickup_pulses": math.floor(self._phase)}
