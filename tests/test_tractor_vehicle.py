"""Tractor vehicle dynamics of seed 004 (section 3.7, eqs 3.9-3.16, Table II), alone.

Printed figures held here (seed 004, Dere 2017, Table II): m = 2200 kg, alpha = 6 N/(m/s)^2,
b_w = 0.035 N m s/rad, R_wheel = 0.5 m, mu_f = 0.015, g = 9.81 m/s^2, mu_r = 0.9; the grade in
degrees. Each force of eqs 3.10 and 3.13-3.16 is checked against a hand computation to 1e-9
relative (the model is the formula itself); the integration (ODE3 at 1 ms) against the closed-form
coast-down under constant forces to 1e-6 relative, and balances to 1e-9.
"""

from __future__ import annotations

import math

import pytest

from plant_models.tractor.vehicle import Vehicle
from rig.errors import ConfigError

M, ALPHA, BW, R, MU_F, G, MU_R = 2200.0, 6.0, 0.035, 0.5, 0.015, 9.81, 0.9  # Table II
M_44000_LB = 44000 * 0.45359237  # 19958 kg, sections 4.1 and 5


def vehicle(speed_kmh: float = 0.0, **inputs: float) -> Vehicle:
    v = Vehicle({"initial_speed_kmh": speed_kmh}) if speed_kmh else Vehicle()
    v.inputs.update(inputs)
    v.reset()
    return v


def run(v: Vehicle, seconds: float, dt: float = 0.01) -> None:
    for k in range(round(seconds / dt)):
        v.step(k * dt, dt)


@pytest.mark.parametrize("speed_kmh", [5.0, 25.0, 60.0, -10.0])
@pytest.mark.parametrize("grade_deg", [0.0, 5.71, 11.31, -8.0])
def test_each_force_against_hand_computation(speed_kmh: float, grade_deg: float) -> None:
    """F_roll (3.13), F_drag (3.14), F_gravity (3.15), F_damp (3.16), F_traction (3.10) as printed."""
    v = vehicle(speed_kmh, grade_deg=grade_deg, axle_torque_nm=4000.0)
    y = v.outputs
    vs = speed_kmh / 3.6
    beta = grade_deg * math.pi / 180.0
    sgn = math.copysign(1.0, vs)
    assert y["rolling_force_n"] == pytest.approx(sgn * MU_F * M * G * math.cos(beta), rel=1e-9)  # (3.13)
    assert y["drag_force_n"] == pytest.approx(ALPHA * vs * vs * sgn, rel=1e-9)  # (3.14)
    assert y["gravity_force_n"] == pytest.approx(M * G * math.sin(beta), rel=1e-9, abs=1e-9)  # (3.15)
    assert y["damping_force_n"] == pytest.approx(BW * vs / R, rel=1e-9)  # (3.16)
    assert y["traction_force_n"] == pytest.approx(MU_R / R * 4000.0, rel=1e-9)  # (3.10)
    total = (MU_R * 4000.0 / R - sgn * MU_F * M * G * math.cos(beta) - ALPHA * vs * abs(vs)
             - BW * vs / R - M * G * math.sin(beta))
    assert y["acceleration_mps2"] == pytest.approx(total / M, rel=1e-9)  # (3.9)
    assert y["speed_kmh"] == pytest.approx(speed_kmh, rel=1e-12)
    assert y["wheel_speed_rpm"] == pytest.approx(vs / R * 30.0 / math.pi, rel=1e-12)


def test_mass_override_scales_the_mass_forces() -> None:
    """vehicle.mass_kg = 19958 (44,000 lb): rolling and gravity scale with it, drag does not."""
    v = Vehicle({"mass_kg": M_44000_LB, "initial_speed_kmh": 25.0})
    v.inputs["grade_deg"] = 5.71
    v.reset()
    beta = 5.71 * math.pi / 180.0
    assert v.outputs["rolling_force_n"] == pytest.approx(MU_F * M_44000_LB * G * math.cos(beta), rel=1e-9)
    assert v.outputs["gravity_force_n"] == pytest.approx(M_44000_LB * G * math.sin(beta), rel=1e-9)
    assert v.outputs["drag_force_n"] == pytest.approx(ALPHA * (25 / 3.6) ** 2, rel=1e-9)


def test_coast_down_against_closed_form() -> None:
    """No drive, flat: m dV/dt = -(mu_f m g + alpha V^2 + b_w V / R); the speed after 20 s against an
    accurate integration of the same ODE (RK4 at 1e-4 s) to 1e-6, and it never turns backwards."""
    v0 = 60.0 / 3.6
    v = vehicle(60.0)
    run(v, 20.0)

    def acc(s: float) -> float:
        return -(MU_F * M * G + ALPHA * s * s + BW * s / R) / M

    s, h = v0, 1e-4
    for _ in range(round(20.0 / h)):
        k1 = acc(s)
        k2 = acc(s + 0.5 * h * k1)
        k3 = acc(s + 0.5 * h * k2)
        k4 = acc(s + h * k3)
        s += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert v.outputs["speed_mps"] == pytest.approx(s, rel=1e-6)
    assert v.outputs["speed_mps"] < v0 * 0.8  # it does slow down: ~0.15 m/s^2 of rolling alone
    run(v, 200.0)
    assert v.outputs["speed_mps"] == 0.0  # stopped by rolling resistance, not reversed


@pytest.mark.parametrize(("speed_kmh", "grade_deg"), [(25.0, 0.0), (25.0, 5.71), (8.0, 11.31)])
def test_constant_speed_when_traction_balances_the_load(speed_kmh: float, grade_deg: float) -> None:
    """Axle torque = R / mu_r x F_load holds the speed (eq 3.9 with dV/dt = 0)."""
    vs = speed_kmh / 3.6
    beta = grade_deg * math.pi / 180.0
    f_load = MU_F * M * G * math.cos(beta) + ALPHA * vs * vs + BW * vs / R + M * G * math.sin(beta)
    v = vehicle(speed_kmh, grade_deg=grade_deg, axle_torque_nm=f_load * R / MU_R)
    assert v.outputs["acceleration_mps2"] == pytest.approx(0.0, abs=1e-9)
    run(v, 10.0)
    assert v.outputs["speed_kmh"] == pytest.approx(speed_kmh, rel=1e-9)


def test_brake_force_and_stop() -> None:
    """Brake 50 % = 50 kN (max_brake_force_kn 100, chosen) against the motion; stops and stays stopped."""
    v = vehicle(30.0, brake_pct=50.0)
    assert v.outputs["brake_force_n"] == pytest.approx(50e3, rel=1e-12)
    decel = (50e3 + MU_F * M * G + ALPHA * (30 / 3.6) ** 2 + BW * (30 / 3.6) / R) / M
    assert v.outputs["acceleration_mps2"] == pytest.approx(-decel, rel=1e-9)
    run(v, 2.0)
    assert v.outputs["speed_mps"] == 0.0
    v.inputs["brake_pct"] = 250.0  # clamped to 100 %
    v.inputs["axle_torque_nm"] = 100e3 * R / MU_R * 0.99  # just below what 100 kN + rolling holds
    run(v, 2.0)
    assert v.outputs["speed_mps"] == 0.0
    assert v.outputs["brake_force_n"] == pytest.approx(100e3 * 0.99 - MU_F * M * G, rel=1e-3)


def test_braked_tractor_stands_on_a_grade_and_rolls_back_unbraked() -> None:
    """Stiction: 20 % brake holds 2200 kg on 11.31 deg (4.2 kN of gravity); without it, it rolls back."""
    v = vehicle(0.0, grade_deg=11.31, brake_pct=20.0)
    run(v, 5.0)
    assert v.outputs["speed_mps"] == 0.0
    v.inputs["brake_pct"] = 0.0
    run(v, 2.0)
    assert v.outputs["speed_mps"] < -1.0


def test_drawbar_load_and_drawbar_pull() -> None:
    """The load car's force opposes the motion; DP = F_traction - mu_f m g cos(beta) (sec. 5) and at
    constant speed on the flat equals the drawbar load plus drag and damping."""
    vs = 9.54 / 3.6
    v = Vehicle({"mass_kg": M_44000_LB, "rolling_coefficient": 0.020, "initial_speed_kmh": 9.54})
    load_kn = 80.0
    rr = 0.020 * M_44000_LB * G  # RR = GVW C / 1000, C = 20: 3.914 kN
    torque = (load_kn * 1e3 + rr + ALPHA * vs * vs + BW * vs / R) * R / MU_R
    v.inputs.update(drawbar_load_kn=load_kn, axle_torque_nm=torque)
    v.reset()
    run(v, 5.0)
    assert v.outputs["speed_kmh"] == pytest.approx(9.54, rel=1e-9)
    assert v.outputs["drawbar_load_force_n"] == pytest.approx(load_kn * 1e3, rel=1e-12)
    assert rr == pytest.approx(44000 * 20 / 1000 * 4.4482216, rel=1e-3)  # 880 lbf (g 9.81, not 9.80665)
    dp = v.outputs["drawbar_pull_kn"]
    assert dp == pytest.approx((MU_R * torque / R - rr) / 1e3, rel=1e-9)
    assert dp == pytest.approx(load_kn + (ALPHA * vs * vs + BW * vs / R) / 1e3, rel=1e-9)
    v.inputs["axle_torque_nm"] = 0.0  # no drive: the load car stops the tractor, does not pull it back
    run(v, 5.0)
    assert v.outputs["speed_mps"] == 0.0
    v.inputs["axle_torque_nm"] = -1e4  # pushed backwards: DP negative
    v.reset()
    assert v.outputs["drawbar_pull_kn"] < 0.0


def test_reflected_mass_slows_the_acceleration() -> None:
    """Coupled use: the driveline's reflected mass adds to m in eq 3.9."""
    a = vehicle(10.0, axle_torque_nm=5000.0).outputs["acceleration_mps2"]
    b = vehicle(10.0, axle_torque_nm=5000.0, reflected_mass_kg=M).outputs["acceleration_mps2"]
    assert b == pytest.approx(a / 2.0, rel=1e-12)


def test_bad_parameters_are_one_line_errors() -> None:
    for key, value in (("mass_kg", 0.0), ("wheel_radius_m", -1.0), ("traction_coefficient", 5.0)):
        with pytest.raises(ConfigError) as e:
            Vehicle({key: value})
        assert key in str(e.value) and "\n" not in str(e.value)
