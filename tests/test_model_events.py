"""A model's :class:`rig.model.ModelEvent` reaches the run's event sinks and the MCAP log, once each."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import yaml

from rig.clock import VirtualClock
from rig.config import parse_config
from rig.log.reader import iter_messages
from rig.loop import Rig
from rig.model import Model, ModelEvent, Port
from rig.sinks import MemorySink

ROOT = Path(__file__).resolve().parents[1]
EMFS = ROOT / "configs" / "emfs_fuel.yaml"


class Announcer(Model):
    """Reports each crossing of 50 deg by its input, up or down, as a ModelEvent."""

    INPUTS: ClassVar[dict[str, Port]] = {"pla_deg": Port("deg", 0.0)}
    OUTPUTS: ClassVar[dict[str, Port]] = {}

    def reset(self) -> None:
        self.above = False

    def step(self, t: float, dt: float) -> None:
        above = self.inputs["pla_deg"] > 50.0
        if above != self.above:
            self.above = above
            word = "above" if above else "below"
            self.pending_events.append(
                ModelEvent(t, "cross", f"PLA {word} 50 deg", {"pla_deg": self.inputs["pla_deg"], "node": "spoof"})
            )


def config(tmp_path: Path) -> Any:
    doc: dict[str, Any] = yaml.safe_load(EMFS.read_text())
    doc["bus"] = "local:model_events"
    doc["duration_s"] = 20
    doc["nodes"]["announcer"] = {"model": "test_model_events:Announcer",
                                 "inputs": {"pla_deg": "RIG_Operator.PowerLeverAngle"}}
    doc["roles"]["ecu"]["nodes"].append("announcer")
    return parse_config(doc, EMFS, yaml.safe_dump(doc))


def test_model_events_reach_the_sinks_and_the_log(tmp_path: Path) -> None:
    sink, log = MemorySink(), tmp_path / "ev.mcap"
    with Rig(config(tmp_path), clock=VirtualClock(), log_path=log, sinks=[sink]) as rig:
        rig.run()
    got = [e for e in sink.events if e.kind == "model"]
    assert [e.text for e in got] == ["announcer: PLA above 50 deg", "announcer: PLA below 50 deg"]
    first = got[0]
    # the rig's own fields win over a model's field of the same name
    assert first.fields["node"] == "announcer" and first.fields["what"] == "cross"
    assert first.fields["pla_deg"] > 50.0
    # the PLA ramps 10 -> 90 deg over 8-9 s and 90 -> 30 over 18-19 s: 50 deg at 8.5 s and 18.67 s
    assert 8.5 <= first.fields["t_model_s"] <= 8.52 and 18.66 <= got[1].fields["t_model_s"] <= 18.69
    texts = [m["text"] for _, _, m in iter_messages(log, ["/rig/events"]) if m["kind"] == "model"]
    assert texts == [e.text for e in got]


def test_a_model_alone_keeps_its_events() -> None:
    m = Announcer()
    m.inputs["pla_deg"] = 60.0
    m.step(0.0, 0.01)
    m.step(0.01, 0.01)
    assert [e.text for e in m.pending_events] == ["PLA above 50 deg"]
