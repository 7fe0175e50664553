"""Nodes the rig itself provides: stimulus profiles that stand in for an operator or a test bench.

A :class:`Profile` plays piecewise-linear (or stepped) time tables on its outputs, e.g. the power
lever angle of the EMFS bench or the driver's torque request of the FHEV rig.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rig.errors import ConfigError
from rig.model import Model, Overrides, Params, Port, load_params, params_from_mapping

_ENTRY_KEYS = frozenset({"unit", "points", "interpolate"})


class Profile(Model):
    """Time tables on outputs.

    Parameters (inline in the rig config, ``params:``)::

        outputs:
          pla_deg: {unit: deg, points: [[0, 10], [5, 10], [7, 90]], interpolate: linear}
          run:     {unit: "-", points: [[0, 1]], interpolate: step}

    ``points`` are ``[t_s, value]`` with increasing times; before the first point the first value
    holds, after the last the last value holds. The same ``outputs`` may come from a parameter
    file (``params: operator.yaml`` with ``outputs: {value: {...}, unit: "-", source: ...}``).
    Errors name the config key (``configs/x.yaml: nodes.operator.params``) or the file.
    """

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        params = self._params(params)
        self._tables, outputs = self._parse(params)
        self.OUTPUTS = outputs  # type: ignore[misc]  # per-instance ports
        super().__init__(params)

    @classmethod
    def declared_ports(
        cls, params: Params | Mapping[str, Any] | str | Path | None = None
    ) -> tuple[Mapping[str, Port], Mapping[str, Port]]:
        return cls.INPUTS, cls._parse(cls._params(params))[1]

    @staticmethod
    def _params(params: Params | Mapping[str, Any] | str | Path | None) -> Params:
        if isinstance(params, str | Path):
            return load_params(params)
        if isinstance(params, Mapping) and not isinstance(params, Params):
            origin = params.origin if isinstance(params, Overrides) else "Profile params"
            extra = sorted(str(k) for k in params if k != "outputs")
            if extra:
                raise ConfigError(f"{origin}: unknown Profile parameter(s) {', '.join(extra)} (allowed: outputs).")
            return params_from_mapping(
                {"outputs": {"value": params.get("outputs"), "unit": "-", "source": "rig config"}}, origin
            )
        if not isinstance(params, Params):
            raise ConfigError("Profile: needs params with an 'outputs' mapping (inline in the rig config or a parameter file).")
        return params

    @staticmethod
    def _parse(params: Params) -> tuple[dict[str, tuple[list[float], list[float], bool]], dict[str, Port]]:
        """The time tables (times, values, stepped) and the output ports of ``params``."""
        table = params["outputs"]
        where = params.origin_of("outputs")
        if not isinstance(table, Mapping) or not table:
            raise ConfigError(f"{where}: Profile 'outputs' must be a non-empty mapping name -> {{points}}.")
        tables: dict[str, tuple[list[float], list[float], bool]] = {}
        outputs: dict[str, Port] = {}
        for name, entry in table.items():
            if not isinstance(entry, Mapping) or "points" not in entry:
                raise ConfigError(f'{where}: Profile output "{name}" needs "points: [[t_s, value], ...]".')
            extra = sorted(str(k) for k in entry if k not in _ENTRY_KEYS)
            if extra:
                raise ConfigError(
                    f'{where}: Profile output "{name}" has unknown key(s) {", ".join(extra)} '
                    f'(allowed: {", ".join(sorted(_ENTRY_KEYS))}).'
                )
            pts = entry["points"]
            if not isinstance(pts, list) or not pts or not all(
                isinstance(p, list | tuple) and len(p) == 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in p)
                for p in pts
            ):
                shown = repr(pts) if len(repr(pts)) <= 80 else f"{repr(pts)[:77]}..."
                raise ConfigError(f'{where}: Profile output "{name}" points must be [[t_s, value], ...], but got {shown}.')
            ts = [float(p[0]) for p in pts]
            vs = [float(p[1]) for p in pts]
            if not all(math.isfinite(v) for v in ts + vs):
                bad_point = next(i for i in range(len(ts)) if not (math.isfinite(ts[i]) and math.isfinite(vs[i])))
                raise ConfigError(f'{where}: Profile output "{name}" point {bad_point} is not finite: {pts[bad_point]}.')
            bad = next((i for i in range(1, len(ts)) if ts[i] < ts[i - 1]), None)
            if bad is not None:
                raise ConfigError(
                    f'{where}: Profile output "{name}" times must not decrease, but point {bad} has t={ts[bad]} after t={ts[bad - 1]}.'
                )
            mode = entry.get("interpolate", "linear")
            if mode not in ("linear", "step"):
                raise ConfigError(f'{where}: Profile output "{name}" interpolate must be linear or step, but got "{mode}".')
            unit = entry.get("unit", "-")
            if not isinstance(unit, str):
                raise ConfigError(f'{where}: Profile output "{name}" unit must be a string, but got {unit!r}.')
            tables[str(name)] = (ts, vs, mode == "step")
            outputs[str(name)] = Port(unit, vs[0], "profile")
        return tables, outputs

    @staticmethod
    def value_at(t: float, ts: list[float], vs: list[float], step: bool) -> float:
        i = bisect.bisect_right(ts, t)
        if i == 0:
            return vs[0]
        if i >= len(ts) or step:
            return vs[i - 1]
        t0, t1 = ts[i - 1], ts[i]
        if t1 == t0:
            return vs[i]
        return vs[i - 1] + (vs[i] - vs[i - 1]) * (t - t0) / (t1 - t0)

    def reset(self) -> None:
        # per output: the index of the first point after the current time (times only increase
        # within a run, so each step moves it forward instead of searching the table)
        self._cursor = {name: 0 for name in self._tables}
        self._last_t = -math.inf
        for name, (ts, vs, step) in self._tables.items():
            self.outputs[name] = self.value_at(0.0, ts, vs, step)

    def step(self, t: float, dt: float) -> None:
        te = t + dt
        if te < self._last_t:  # time went back (a new run on the same node): search again
            self._cursor = {name: bisect.bisect_right(tab[0], te) for name, tab in self._tables.items()}
        self._last_t = te
        out, cursor = self.outputs, self._cursor
        for name, (ts, vs, step) in self._tables.items():
            i = cursor[name]
            n = len(ts)
            while i < n and ts[i] <= te:
                i += 1
            cursor[name] = i
            if i == 0:
                out[name] = vs[0]
            elif i >= n or step:
                out[name] = vs[i - 1]
            else:
                t0, t1 = ts[i - 1], ts[i]
                out[name] = vs[i - 1] + (vs[i] - vs[i - 1]) * (te - t0) / (t1 - t0) if t1 > t0 else vs[i]
