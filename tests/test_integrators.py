"""The compiled fixed-step integrators against a closed-form solution, and their order."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant_models.integrators import ode3_advance, rk4_advance, workspace


@njit(cache=True)
def oscillator(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, dx: np.ndarray) -> None:
    """Damped oscillator: x'' + 2 zeta w x' + w^2 x = w^2 u."""
    w, zeta = p[0], p[1]
    dx[0] = x[1]
    dx[1] = w * w * (u[0] - x[0]) - 2.0 * zeta * w * x[1]


def exact(t: float, w: float, zeta: float) -> float:
    wd = w * math.sqrt(1 - zeta**2)
    return 1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta * w / wd * math.sin(wd * t))


def error(advance: object, h: float) -> float:
    p = np.array([20.0, 0.3])
    x = np.zeros(2)
    n = round(1.0 / h)
    advance(oscillator, 0.0, x, np.array([1.0]), p, h, n, workspace(2))  # type: ignore[operator]
    return abs(x[0] - exact(1.0, 20.0, 0.3))


def test_ode3_is_third_order() -> None:
    e1, e2 = error(ode3_advance, 1e-3), error(ode3_advance, 5e-4)
    assert e1 < 1e-6
    assert 6.0 < e1 / e2 < 10.0  # halving h divides the error by ~2^3


def test_rk4_is_fourth_order() -> None:
    e1, e2 = error(rk4_advance, 2e-3), error(rk4_advance, 1e-3)
    assert e1 < 1e-6
    assert 12.0 < e1 / e2 < 20.0


def test_returns_end_time_and_updates_in_place() -> None:
    x = np.zeros(2)
    t = ode3_advance(oscillator, 1.0, x, np.array([1.0]), np.array([20.0, 0.3]), 1e-4, 100, workspace(2))
    assert abs(t - 1.01) < 1e-12
    assert x[0] > 0.0
