"""The Model wrapper every compiled component shares (docs/PLANT_MODELS.md).

A component module provides compiled ``advance(t, x, u, p, h, n, w)``, ``outputs(t, x, u, p, y)``,
``post_step(t, x, u, p)`` and ``initial_state(p)``, and a Python ``pack(params)``. Its Model class
derives from :class:`CompiledModel`, names those functions and the order of its vectors, and gets
``step``/``reset``/``states`` from here::

    class Driveline(CompiledModel):
        INPUTS = {...}; OUTPUTS = {...}; PARAMS_FILE = ...
        KERNELS = Kernels(advance, outputs, post_step, initial_state)
        INPUT_ORDER = ("engine_torque_nm", ...)     # U_* index order
        OUTPUT_ORDER = ("engine_speed_rpm", ...)    # Y_* index order
        STATE_NAMES = ("engine_speed_radps", ...)   # X_* index order

        def compile_params(self, params):           # -> (packed p, substep h [s])
            p = pack(params)
            return p, float(p[P_SUBSTEP])

Attributes: ``p`` packed parameters, ``h`` substep [s], ``x`` state, ``u``/``y`` input and output
vectors, ``w`` the integrator workspace; ``step(t, dt)`` takes ``ceil(dt / h)`` substeps so none
is longer than ``h``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from plant_models.integrators import FloatArray, workspace
from rig.errors import ConfigError
from rig.model import Model, Params


def index_order(index: Mapping[str, int]) -> tuple[str, ...]:
    """Port names in the order of their vector indices (``{"b": 1, "a": 0}`` -> ``("a", "b")``): the
    ``INPUT_ORDER``/``OUTPUT_ORDER`` of a component that maps each port to its ``U_*``/``Y_*``."""
    return tuple(sorted(index, key=index.__getitem__))


@dataclass(frozen=True)
class Kernels:
    """A component's compiled functions (see the module docstring)."""

    advance: Callable[..., float]
    outputs: Callable[..., None]
    post_step: Callable[..., None]
    initial_state: Callable[..., FloatArray]


class CompiledModel(Model):
    """``rig.model.Model`` over a component's compiled kernels."""

    KERNELS: ClassVar[Kernels]
    INPUT_ORDER: ClassVar[tuple[str, ...]]
    OUTPUT_ORDER: ClassVar[tuple[str, ...]]
    STATE_NAMES: ClassVar[tuple[str, ...]]
    #: apply ``post_step`` at reset (input-driven references at once); off where ``post_step``
    #: latches on time events (a PWM period) that the first ``advance`` must see
    POST_STEP_ON_RESET: ClassVar[bool] = False

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        resolved = self.resolve_params(params)
        self.p, self.h = self.compile_params(resolved)
        if not self.h > 0.0:
            raise ConfigError(f"{resolved.origin}: expected a substep greater than 0 s, but got {self.h}.")
        nx = len(self.STATE_NAMES)
        self.x: FloatArray = np.zeros(nx)
        self.u: FloatArray = np.zeros(len(self.INPUT_ORDER))
        self.y: FloatArray = np.zeros(len(self.OUTPUT_ORDER))
        self.w: FloatArray = workspace(nx)
        super().__init__(resolved)
        defaults = self.param_defaults(resolved)
        if defaults:
            self.inputs.update(defaults)
            self.reset()

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        """Packed SI parameter vector and the substep [s]."""
        raise NotImplementedError

    def param_defaults(self, params: Params) -> dict[str, float]:
        """Input values that come from the parameter file (e.g. a nominal supply voltage)."""
        return {}

    def _read_inputs(self) -> None:
        u, inputs = self.u, self.inputs
        for k, name in enumerate(self.INPUT_ORDER):
            v = float(inputs[name])
            if not math.isfinite(v):
                raise ValueError(f'{type(self).__name__}: input "{name}" must be finite, but got {v}.')
            u[k] = v

    def _write_outputs(self, t: float) -> None:
        self.KERNELS.outputs(t, self.x, self.u, self.p, self.y)
        y, out = self.y, self.outputs
        for k, name in enumerate(self.OUTPUT_ORDER):
            out[name] = float(y[k])

    def reset(self) -> None:
        k = self.KERNELS
        self.x = k.initial_state(self.p)
        self._read_inputs()
        if self.POST_STEP_ON_RESET:
            k.post_step(0.0, self.x, self.u, self.p)
        self._write_outputs(0.0)

    def step(self, t: float, dt: float) -> None:
        if not dt > 0.0:
            raise ConfigError(f"{type(self).__name__}.step: expected dt greater than 0 s, but got {dt}.")
        n = max(1, math.ceil(dt / self.h - 1e-9))
        self._read_inputs()
        self.KERNELS.advance(t, self.x, self.u, self.p, dt / n, n, self.w)
        self._write_outputs(t + dt)

    def states(self) -> dict[str, float]:
        return {name: float(v) for name, v in zip(self.STATE_NAMES, self.x, strict=True)}
