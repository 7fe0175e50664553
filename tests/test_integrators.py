"""The compiled fixed-step integrators against a closed-form solution, and their order."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant_models.integrators import kernel, ode3_advance, ode3_substeps, workspace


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


def test_returns_end_time_and_updates_in_place() -> None:
    x = np.zeros(2)
    t = ode3_advance(oscillator, 1.0, x, np.array([1.0]), np.array([20.0, 0.3]), 1e-4, 100, workspace(2))
    assert abs(t - 1.01) < 1e-12
    assert x[0] > 0.0


@njit(cache=True)
def clamp_nonnegative(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> None:
    if x[0] < 0.0:
        x[0] = 0.0


@kernel
def advance_with_clamp(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float, n: int, w: np.ndarray) -> float:
    return ode3_substeps(oscillator, clamp_nonnegative, t, x, u, p, h, n, w)


def test_inlined_substeps_match_ode3_advance_and_apply_post_step() -> None:
    p, u = np.array([20.0, 0.3]), np.array([1.0])
    a, b = np.zeros(2), np.zeros(2)
    ode3_advance(oscillator, 0.0, a, u, p, 1e-4, 500, workspace(2))
    advance_with_clamp(0.0, b, u, p, 1e-4, 500, workspace(2))
    assert np.array_equal(a, b)  # the oscillator stays >= 0 from rest with u = 1 for 50 ms
    c = np.array([-1.0, 0.0])
    advance_with_clamp(0.0, c, np.array([-1.0]), p, 1e-4, 10, workspace(2))
    assert c[0] == 0.0  # the post-step clamp acted
