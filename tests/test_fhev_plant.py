"""The FHEV plant in the loop over CAN (configs/fhev_plant.yaml), with the scripted VCU stand-in.

The components are validated against the paper's figures in their own tests
(test_fhev_engine/isg/hsv/clutch_actuator/driveline); here the coupled plant must produce every
feedback signal of dbc/fhev_powertrain.dbc and run an open-loop engine start over the bus.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from plant_models.fhev.powertrain import Powertrain
from rig.clock import VirtualClock
from rig.config import load_config
from rig.dbc import load_dbc
from rig.errors import ConfigError
from rig.log.reader import iter_messages
from rig.loop import Rig

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "fhev_plant.yaml"
SIMULATED_ECUS = {"ISG", "HSV", "ECM"}  # the inverter, the HSV driver and the engine ECU are the rig's


def test_plant_produces_every_feedback_signal() -> None:
    db = load_dbc(ROOT / "dbc" / "fhev_powertrain.dbc")
    doc = yaml.safe_load(CONFIG.read_text())
    bound = {ref for node in doc["nodes"].values() for ref in (node.get("outputs") or {}).values()}
    missing = []
    for msg in db.messages:
        if set(msg.senders) & SIMULATED_ECUS or msg.name == "RIG_Vehicle":
            for sig in msg.signals:
                if sig.name.endswith(("_CRC", "_Counter")):
                    continue
                if f"{msg.name}.{sig.name}" not in bound:
                    missing.append(f"{msg.name}.{sig.name}")
    assert not missing, f"plant feedback not produced: {missing}"


def series(path: Path, message: str, signal: str) -> list[tuple[float, float]]:
    t0 = None
    out = []
    for _, t_ns, m in iter_messages(path, [f"/signals/{message}"]):
        t0 = t_ns if t0 is None else t0
        out.append(((t_ns - t0) / 1e9, float(m[signal])))
    return out


def at(s: list[tuple[float, float]], t: float) -> float:
    return min(s, key=lambda p: abs(p[0] - t))[1]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    log = tmp_path_factory.mktemp("fhev") / "fhev.mcap"
    with Rig(load_config(CONFIG), clock=VirtualClock(), log_path=log) as rig:
        return rig.run(), log


def test_open_loop_engine_start_over_can(run: tuple[Any, Path]) -> None:
    result, log = run
    st = result.stats
    assert st.decode_errors == 0 and st.timeouts == 0 and sum(v for k, v in st.e2e.items() if k not in ("OK", "INITIAL")) == 0
    veh = series(log, "RIG_Vehicle", "Veh_Speed")
    eng = series(log, "ECM_Engine", "Eng_Speed")
    state = series(log, "ECM_Engine", "Eng_State")
    press = series(log, "HSV_ClutchFeedback", "Clutch_Pressure")
    isg = series(log, "ISG_Feedback", "ISG_SpeedActual")
    # electric drive on the ISG: the vehicle moves, the engine stands still
    assert at(veh, 5.9) > at(veh, 1.0) + 5.0
    assert at(eng, 5.9) == 0.0 and at(state, 5.9) == 0
    # the HSV fills the clutch from 6 s: pressure builds, the engine is dragged up, then fires
    assert at(press, 5.9) < 0.5 < at(press, 6.5)
    assert max(v for t, v in eng if t < 7.0) > 200.0
    assert any(v == 2 for t, v in state if t > 6.9)  # Running
    # by the end the clutch is locked: engine and ISG turn together (DBC resolution 0.5 r/min)
    assert at(eng, 9.99) == pytest.approx(at(isg, 9.99), abs=2.0)
    assert at(eng, 9.99) > 800.0


def test_component_substeps_and_overrides() -> None:
    m = Powertrain({"engine.substep_s": 2e-4, "driveline.vehicle_mass_kg": 1600.0})
    assert m.he == pytest.approx(2e-4) and m.hi == pytest.approx(1e-4) and m.hh == pytest.approx(4e-5)
    with pytest.raises(ConfigError, match="whole multiple of the coupling step"):
        Powertrain({"engine.substep_s": 2.5e-4})
    with pytest.raises(ConfigError, match="names no component"):
        Powertrain({"wheels.radius": 0.3})


def test_static_variant_is_the_dynamic_plant_without_its_dynamics() -> None:
    """The "traditional" models (seed 000 section 6.1) come from the same parameters: the engine map
    is the mean-value engine's steady state and the clutch force the hydraulics' steady state."""
    from plant_models.fhev.engine import Engine
    from plant_models.fhev.hydraulics import ClutchHydraulics

    static = Powertrain({"variant": "static"})
    for n, alpha in ((1500.0, 10.0), (2500.0, 20.0), (800.0, 6.0)):
        e = Engine({"substep_s": 1e-4})
        e.inputs.update(ignition=1.0, speed_rpm=n, throttle_deg=alpha)
        for k in range(4000):
            e.step(k * 1e-3, 1e-3)
        i, j = list(static.map_speeds).index(n), list(static.map_throttles).index(alpha)
        assert static.map_fired[i, j, 0] == pytest.approx(e.outputs["torque_nm"], rel=0.01, abs=0.2), (n, alpha)
    h = ClutchHydraulics({"hsv.mode": "averaged"})
    h.inputs.update(duty_pct=50.0, hsv_enable=1.0)
    for k in range(3000):
        h.step(k * 1e-3, 1e-3)
    k50 = list(static.clutch_duties).index(50.0)
    assert static.clutch_table[k50, 0] == pytest.approx(h.outputs["clutch_force_n"], rel=0.02)
    # the static ISG gives its request at once; the static clutch force follows the duty at once
    static.inputs.update(isg_mode=1.0, isg_torque_request_nm=80.0, gear=1.0, hsv_enable=1.0, hsv_duty_pct=50.0)
    static.step(0.0, 1e-3)
    assert static.outputs["isg_torque_nm"] == pytest.approx(80.0)
    assert static.states()["clutch_force_n"] == pytest.approx(static.clutch_table[k50, 0], rel=1e-6)
    with pytest.raises(ConfigError, match='"variant" must be'):
        Powertrain({"variant": "quasi"})
