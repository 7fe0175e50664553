"""Linear time-invariant blocks: transfer-function realisation and exact discretisation.

Polynomials are coefficient lists, highest power of s first (as printed in papers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Cancellation:
    """A pole and a zero removed together by :func:`minimal_realisation`."""

    pole: complex
    zero: complex
    distance: float


def minimal_realisation(
    num: list[float], den: list[float], rel_tol: float
) -> tuple[FloatArray, FloatArray, list[Cancellation]]:
    """Remove pole/zero pairs closer than ``rel_tol * |pole|`` (complex pairs go together).

    The leading coefficient of the numerator is kept, so the response at high
    frequency (the first instants of a step) is unchanged. Returns the reduced
    numerator and monic denominator and the list of cancellations.
    """
    n = np.asarray(num, dtype=float)
    d = np.asarray(den, dtype=float)
    gain = n[0] / d[0]
    zeros = list(np.roots(n))
    poles = list(np.roots(d))
    removed: list[Cancellation] = []
    for p in sorted(poles, key=lambda c: (abs(c), c.imag)):
        if not zeros:
            break
        dist = [abs(p - z) for z in zeros]
        i = int(np.argmin(dist))
        if dist[i] <= rel_tol * abs(p):
            removed.append(Cancellation(complex(p), complex(zeros[i]), float(dist[i])))
            zeros.pop(i)
            poles.remove(p)
    num_r = gain * np.real(np.poly(zeros)) if zeros else np.array([gain])
    den_r = np.real(np.poly(poles))
    return num_r.astype(float), den_r.astype(float), removed


def tf2ss(num: FloatArray, den: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Controllable canonical state space (A, B, C, D) of a proper transfer function."""
    d = np.asarray(den, dtype=float)
    n = np.asarray(num, dtype=float)
    d = d / d[0]
    n = n / den[0]
    order = len(d) - 1
    if len(n) > len(d):
        raise ValueError(f"transfer function must be proper, but numerator degree {len(n) - 1} > {order}.")
    n = np.concatenate([np.zeros(len(d) - len(n)), n])
    D = np.array([[n[0]]])
    r = n[1:] - n[0] * d[1:]  # strictly proper remainder
    A = np.zeros((order, order))
    A[0, :] = -d[1:]
    A[1:, :-1] = np.eye(order - 1)
    B = np.zeros((order, 1))
    B[0, 0] = 1.0
    C = r.reshape(1, order)
    return A, B, C, D


def expm(M: FloatArray) -> FloatArray:
    """Matrix exponential by scaling and squaring with a Taylor series (small dense matrices)."""
    norm = float(np.max(np.sum(np.abs(M), axis=1))) if M.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    X = M / (2.0**s)
    term = np.eye(M.shape[0])
    out = term.copy()
    for k in range(1, 20):
        term = term @ X / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def c2d_zoh(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation: x[k+1] = Ad x[k] + Bd u[k]."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


def step_response(num: list[float] | FloatArray, den: list[float] | FloatArray, t: FloatArray) -> FloatArray:
    """Unit-step response of num/den at uniformly spaced times ``t`` (exact ZOH, step held)."""
    A, B, C, D = tf2ss(np.asarray(num, float), np.asarray(den, float))
    dt = float(t[1] - t[0])
    Ad, Bd = c2d_zoh(A, B, dt)
    x = np.zeros((A.shape[0], 1))
    y = np.empty(len(t))
    for k in range(len(t)):
        y[k] = float((C @ x)[0, 0] + D[0, 0])
        x = Ad @ x + Bd
    return y
