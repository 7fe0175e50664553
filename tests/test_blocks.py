"""controllers/blocks.py against hand-computed values (all chosen exact in binary floating point)."""

from __future__ import annotations

import math

import pytest

from controllers.blocks import PI, AlphaBetaTracker, LowPass, SlewLimiter, Table1D, clamp, interp
from controllers.decu.fuel_flow import FuelFlowController
from rig.errors import ConfigError


# ---------------------------------------------------------------------------------- PI
def test_pi_step_response_proportional_plus_integral() -> None:
    """Unit error step, kp 2, ki 0.5/s, dt 0.25 s: 2 at once plus 0.125 per step (backward Euler:
    this step's increment is in this step's output), on top of the feed-forward."""
    pi = PI(kp=2.0, ki=0.5, lo=-100.0, hi=100.0)
    out = [pi.step(1.0, 10.0, 0.25) for _ in range(4)]
    assert out == [12.125, 12.25, 12.375, 12.5]
    assert pi.integral == 0.5


def test_pi_forward_form_outputs_the_previous_integral() -> None:
    pi = PI(kp=2.0, ki=0.5, lo=-100.0, hi=100.0, form="forward")
    assert [pi.step(1.0, 0.0, 0.25) for _ in range(4)] == [2.0, 2.125, 2.25, 2.375]
    assert pi.integral == 0.5


def test_pi_clamping_anti_windup_against_an_unclamped_integrator() -> None:
    """Error 1.5 with the output limited to 2: the first step integrates (u = 1.5 < 2), then the
    output sits on the limit and the integrator stops at 0.75; an unclamped integrator keeps
    growing. When the error turns negative the clamped PI leaves the limit at once, the
    unclamped one stays saturated."""
    kp, ki, dt = 1.0, 1.0, 0.5
    clamped = PI(kp, ki, 0.0, 2.0)
    unclamped = PI(kp, ki, -math.inf, math.inf)
    for _ in range(10):
        assert clamped.step(1.5, 0.0, dt) == 2.0
        assert clamp(unclamped.step(1.5, 0.0, dt), 0.0, 2.0) == 2.0
    assert clamped.integral == 0.75  # integrated in the first step only
    assert unclamped.integral == 7.5  # 10 x 1.5 x 0.5
    # error changes sign: u = -0.25 + 0.75 = 0.5 < 2 integrates, I = 0.75 - 0.125, out = -0.25 + I
    assert clamped.step(-0.25, 0.0, dt) == 0.375
    assert clamp(unclamped.step(-0.25, 0.0, dt), 0.0, 2.0) == 2.0  # wound up: u = 7.125, still saturated
    assert unclamped.integral == 7.375


def test_pi_anti_windup_at_the_lower_limit_and_integration_off_the_limit() -> None:
    pi = PI(kp=1.0, ki=1.0, lo=-1.0, hi=1.0)
    assert pi.step(-4.0, 0.0, 0.5) == -1.0
    assert pi.integral == 0.0  # u = -4 is past the lower limit with a negative error
    assert pi.step(0.5, -3.0, 0.5) == -1.0  # on the limit, but the error pulls it off: integrates
    assert pi.integral == 0.25


def test_pi_integrator_separation_and_external_condition() -> None:
    pi = PI(kp=1.0, ki=1.0, lo=-10.0, hi=10.0, band=1.0)
    assert pi.step(2.0, 0.0, 0.5) == 2.0  # |e| > band: proportional only
    assert pi.integral == 0.0
    assert pi.step(0.5, 0.0, 0.5) == 0.75  # within the band: integrates
    assert pi.step(0.5, 0.0, 0.5, integrate=False) == 0.75  # caller holds the integrator
    assert pi.integral == 0.25


def test_pi_hold_and_reset() -> None:
    pi = PI(kp=1.0, ki=1.0, lo=0.0, hi=5.0)
    pi.step(1.0, 0.0, 0.5)
    assert pi.hold(2.0) == 2.5  # feed-forward + frozen integral, no proportional term
    assert pi.hold(6.0) == 5.0  # limited
    assert pi.integral == 0.5
    pi.reset()
    assert pi.integral == 0.0
    assert pi.step(1.0, 0.0, 0.5) == 1.5


# ---------------------------------------------------------------------------------- slew limiter
def test_slew_limiter_turns_a_step_into_a_ramp() -> None:
    s = SlewLimiter(rate=2.0)  # 2 U/s, 0.25 U per 0.125 s step
    assert [s.step(1.0, 0.125) for _ in range(6)] == [0.25, 0.5, 0.75, 1.0, 1.0, 1.0]
    assert [s.step(-0.5, 0.125) for _ in range(7)] == [0.75, 0.5, 0.25, 0.0, -0.25, -0.5, -0.5]


def test_slew_limiter_range_and_reset() -> None:
    s = SlewLimiter(rate=2.0, initial=1.0)
    assert s.step(5.0, 0.125, hi=1.125) == 1.125  # clamped after the step
    assert s.step(5.0, 0.125) == 1.375  # the next step starts from the clamped value
    s.reset(-3.0)
    assert s.value == -3.0
    s.reset()
    assert s.value == 1.0


# ---------------------------------------------------------------------------------- low-pass
def test_low_pass_first_order_step_response_at_any_step_size() -> None:
    # tau dy/dt = x - y from y(0) = 0 to a unit step: y(t) = 1 - exp(-t / tau), exactly, at 1 ms and 10 ms
    for dt in (1e-3, 1e-2):
        f = LowPass(0.2)
        f.reset(0.0)
        y = 0.0
        for _ in range(round(0.2 / dt)):
            y = f.step(1.0, dt)
        assert y == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)


def test_low_pass_starts_on_its_first_sample_and_tau_zero_passes_through() -> None:
    f = LowPass(0.5)
    assert f.step(30.0, 0.01) == 30.0  # no transient from 0 on the first reading
    assert f.step(40.0, 0.01) == pytest.approx(30.0 + 10.0 * (1.0 - math.exp(-0.02)))
    f.reset()
    assert f.step(7.0, 0.01) == 7.0
    g = LowPass(0.0)
    assert g.step(3.0, 0.01) == 3.0 and g.step(-2.0, 0.01) == -2.0
    with pytest.raises(ConfigError, match="time constant"):
        LowPass(-1.0)


# ---------------------------------------------------------------------------------- tracker
def test_alpha_beta_tracker_hand_computed() -> None:
    tr = AlphaBetaTracker(alpha=0.5, beta=0.25)
    assert tr.update(1.0, 0.0) == 1.0  # first sample: value, rate 0
    assert tr.rate == 0.0
    # pred 1, residual 1: x = 1 + 0.5, rate = 0.25 / 1 s x 1
    assert tr.update(2.0, 1.0) == 1.5
    assert tr.rate == 0.25
    assert tr.value(3.0) == 2.0  # extrapolated 2 s at 0.25/s
    # pred 1.75, residual 0.75: x = 2.125, rate = 0.25 + 0.1875
    assert tr.update(2.5, 2.0) == 2.125
    assert tr.rate == 0.4375
    assert tr.update(100.0, 2.0) == 2.125  # no time has passed: ignored
    tr.reset()
    assert (tr.x, tr.rate, tr.started) == (0.0, 0.0, False)
    assert tr.value(5.0) == 0.0


def test_alpha_beta_tracker_follows_a_ramp_without_lag() -> None:
    tr = AlphaBetaTracker(alpha=0.5, beta=0.25)
    for k in range(200):
        t = 0.1 * k
        tr.update(3.0 + 2.0 * t, t)
    assert tr.rate == pytest.approx(2.0, abs=1e-9)
    assert tr.value(20.0) == pytest.approx(43.0, abs=1e-9)


# ---------------------------------------------------------------------------------- table
def test_table_interior_points_and_clamped_ends() -> None:
    t = Table1D("schedule", [0.0, 10.0, 30.0], [100.0, 200.0, 0.0])
    assert t.lookup(5.0) == 150.0
    assert t.lookup(10.0) == 200.0
    assert t.lookup(20.0) == 100.0
    assert t.lookup(25.0) == 50.0
    assert t.lookup(-5.0) == 100.0
    assert t.lookup(40.0) == 0.0
    assert Table1D("one", [1.0], [7.0]).lookup(-3.0) == 7.0


@pytest.mark.parametrize("xs", [[0.0, 10.0, 10.0], [0.0, 10.0, 5.0], [0.0, math.nan, 20.0]])
def test_table_rejects_breakpoints_that_do_not_increase(xs: list[float]) -> None:
    with pytest.raises(ConfigError) as e:
        Table1D("pla_schedule_deg", xs, [1.0, 2.0, 3.0], "decu.yaml")
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith('decu.yaml: table "pla_schedule_deg" breakpoints must increase, but got ')
    assert "(index 2)" in msg or "(index 1)" in msg


def test_table_rejects_mismatched_lengths() -> None:
    with pytest.raises(ConfigError, match=r'table "t" must have 2 values .* but got 3\.'):
        Table1D("t", [0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="at least 1 breakpoint"):
        Table1D("t", [], [])


def test_interp_on_a_non_decreasing_row() -> None:
    """The unchecked form (a 2-D map's row): a flat step in xs is never divided by."""
    xs, ys = [0.0, 5.0, 5.0, 10.0], [0.0, 1.0, 2.0, 3.0]
    assert interp(4.0, xs, ys) == 0.8
    assert interp(5.0, xs, ys) == 2.0
    assert interp(7.5, xs, ys) == 2.5
    assert interp(11.0, xs, ys) == 3.0


def test_fuel_flow_controller_rejects_a_schedule_that_does_not_increase() -> None:
    with pytest.raises(ConfigError, match=r'table "pla_schedule_deg" breakpoints must increase, but got 10\.0 after 30\.0'):
        FuelFlowController({"pla_schedule_deg": [0.0, 30.0, 10.0, 60.0, 90.0, 120.0]})
