"""Channel layout of a rig run log: topics, schema names and their JSON schemas.

Every channel uses the ``json`` message encoding with a ``jsonschema`` schema, which
Foxglove (and ``mcap cat --json``) reads without any plugin:

========================  ===========================  ========================================
topic                     schema                       one message per
========================  ===========================  ========================================
``/can/rx``               ``rig.CanFrame``             received CAN frame
``/can/tx``               ``rig.CanFrame``             transmitted CAN frame
``/signals/<Message>``    ``rig.Signals.<Message>``    decoded message instance (signal fields)
``/nodes/<node>``         ``rig.Node.<node>``          node output/state sample
``/rig/stats``            ``rig.LoopStats``            loop statistics sample (nested object)
``/rig/events``           ``rig.Event``                E2E / timeout / error / info event
========================  ===========================  ========================================

A ``rig.CanFrame`` message looks like::

    {"bus":"can0","id":291,"extended":false,"fd":false,"error":false,"remote":false,
     "brs":false,"esi":false,"dlc":8,"data":"3q2+7wECAwQ=","message":"EngineData"}

The schemas stay inside what Foxglove's JSON-schema parser accepts (its
``parseJsonSchema``): an ``object`` root with ``properties`` of a single ``type`` each -
boolean, string (optionally ``contentEncoding: base64``), number, integer, object, or
array of those - no type unions, no ``null`` type. A non-finite float is written as
``null`` in a ``number`` field (JSON has no NaN; Foxglove shows a gap).

``data`` is base64 (``"contentEncoding": "base64"`` in the schema, so Foxglove shows
bytes); ``dlc`` is the data length in bytes (python-can convention, also for CAN FD),
except for remote frames where it is the requested length; ``id`` of an error frame is
the SocketCAN error class (python-can convention). Timestamps are not repeated inside
messages: the MCAP record's ``log_time``/``publish_time`` (integer ns) carry them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

TOPIC_RX = "/can/rx"
TOPIC_TX = "/can/tx"
TOPIC_SIGNALS_PREFIX = "/signals/"
TOPIC_NODES_PREFIX = "/nodes/"
TOPIC_STATS = "/rig/stats"
TOPIC_EVENTS = "/rig/events"

SCHEMA_FRAME = "rig.CanFrame"
SCHEMA_SIGNALS_PREFIX = "rig.Signals."
SCHEMA_NODE_PREFIX = "rig.Node."
SCHEMA_STATS = "rig.LoopStats"
SCHEMA_EVENT = "rig.Event"

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

EVENT_KINDS = ("e2e", "timeout", "error", "info")

FRAME_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": SCHEMA_FRAME,
    "description": "One CAN / CAN FD frame as seen on the bus (topic tells rx or tx).",
    "type": "object",
    "properties": {
        "bus": {"type": "string", "description": "CAN channel, e.g. can0"},
        "id": {"type": "integer", "description": "arbitration id (error class for error frames)"},
        "extended": {"type": "boolean", "description": "29-bit identifier"},
        "fd": {"type": "boolean", "description": "CAN FD frame"},
        "error": {"type": "boolean", "description": "error frame"},
        "remote": {"type": "boolean", "description": "remote transmission request"},
        "brs": {"type": "boolean", "description": "CAN FD bit rate switch"},
        "esi": {"type": "boolean", "description": "CAN FD error state indicator"},
        "dlc": {"type": "integer", "description": "data length in bytes"},
        "data": {
            "type": "string",
            "contentEncoding": "base64",
            "description": "payload bytes",
        },
        "message": {"type": "string", "description": "DBC message name, empty when unknown"},
    },
    "required": [
        "bus",
        "id",
        "extended",
        "fd",
        "error",
        "remote",
        "brs",
        "esi",
        "dlc",
        "data",
        "message",
    ],
}

EVENT_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": SCHEMA_EVENT,
    "description": "A rig event; extra keyword fields are kept as additional properties.",
    "type": "object",
    "properties": {
        "kind": {"type": "string", "description": "e2e, timeout, error, info, ..."},
        "text": {"type": "string", "description": "one-line human text"},
    },
    "required": ["kind", "text"],
    "additionalProperties": True,
}


def json_type_of(value: Any) -> dict[str, Any] | None:
    """A JSON schema fragment for ``value`` that Foxglove can parse, or None if none fits.

    Mappings recurse (their unsupported members are left out); None, nested arrays and
    unknown types give None.
    """
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": "integer"}
    if isinstance(value, float):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, Mapping):
        props: dict[str, Any] = {}
        for k, v in value.items():
            sub = json_type_of(v)
            if sub is not None:
                props[str(k)] = sub
        return {"type": "object", "properties": props, "additionalProperties": True}
    if isinstance(value, list | tuple):
        items = json_type_of(value[0]) if value else {"type": "number"}
        if items is None or items["type"] == "array":
            return None
        return {"type": "array", "items": items}
    item = getattr(value, "item", None)  # numpy scalar
    if callable(item):
        return json_type_of(item())
    return None


def signals_schema(message: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Schema of ``/signals/<message>``: one number (or string, for choices) per signal."""
    props: dict[str, Any] = {}
    for name, value in values.items():
        if isinstance(value, str) or (
            hasattr(value, "name") and hasattr(value, "value")  # cantools NamedSignalValue
        ):
            props[name] = {"type": "string"}
        else:
            props[name] = {"type": "number"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_SIGNALS_PREFIX + message,
        "description": f"Decoded signals of CAN message {message} (null = not finite).",
        "type": "object",
        "properties": props,
        "additionalProperties": True,
    }


def node_schema(node: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Schema of ``/nodes/<node>``: booleans, numbers and strings."""
    props: dict[str, Any] = {}
    for name, value in values.items():
        if isinstance(value, bool):
            props[name] = {"type": "boolean"}
        elif isinstance(value, str):
            props[name] = {"type": "string"}
        else:
            props[name] = {"type": "number"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_NODE_PREFIX + node,
        "description": f"Outputs and state of node {node} (null = not finite).",
        "type": "object",
        "properties": props,
        "additionalProperties": True,
    }


def stats_schema(stats: Mapping[str, Any]) -> dict[str, Any]:
    """Schema of ``/rig/stats``, derived from the first sample's shape."""
    schema = json_type_of(stats) or {"type": "object", "properties": {}}
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = SCHEMA_STATS
    schema["description"] = "Real-time loop statistics."
    return schema


#: test-sequence records (rig.sequence): kind -> (topic, schema name)
TEST_TOPICS: dict[str, tuple[str, str]] = {
    "step": ("/test/steps", "rig.TestStep"),
    "measurement": ("/test/measurements", "rig.TestMeasurement"),
    "case": ("/test/cases", "rig.TestCase"),
}
_VERDICTS = ["pass", "fail", "error", "skipped", "inconclusive", "aborted"]


def test_record_schema(kind: str) -> dict[str, Any]:
    """Schema of a test record channel: the fields every record of the kind has, and more allowed."""
    common: dict[str, Any] = {
        "case": {"type": "string", "description": "case id (sequence, parameter point)"},
        "name": {"type": "string"},
        "verdict": {"type": "string", "enum": _VERDICTS},
    }
    extra: dict[str, dict[str, Any]] = {
        "step": {"index": {"type": "integer"}, "kind": {"type": "string"}, "attempt": {"type": "integer"},
                 "t_start_ns": {"type": "integer"}, "t_end_ns": {"type": "integer"},
                 "message": {"type": "string"}},
        "measurement": {"value": {"type": ["number", "null"]}, "unit": {"type": "string"},
                        "limits": {"type": "string"},
                        "step": {"type": "integer", "description": "index of its step in the case, -1 for the case itself"}},
        "case": {"params": {"type": "object"}, "t_start_ns": {"type": "integer"},
                 "t_end_ns": {"type": "integer"}, "error": {"type": "string"}},
    }
    topic, title = TEST_TOPICS[kind]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": f"Test sequence {kind} records ({topic}).",
        "type": "object",
        "properties": {**common, **extra[kind]},
        "required": ["case", "name", "verdict"],
        "additionalProperties": True,
    }


def schema_bytes(schema: Mapping[str, Any]) -> bytes:
    """Compact UTF-8 JSON text of a schema, as stored in the MCAP Schema record."""
    return json.dumps(schema, separators=(",", ":"), sort_keys=False).encode()


__all__ = [
    "EVENT_KINDS",
    "EVENT_SCHEMA",
    "FRAME_SCHEMA",
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "SCHEMA_EVENT",
    "SCHEMA_FRAME",
    "SCHEMA_NODE_PREFIX",
    "SCHEMA_SIGNALS_PREFIX",
    "SCHEMA_STATS",
    "TEST_TOPICS",
    "TOPIC_EVENTS",
    "TOPIC_NODES_PREFIX",
    "TOPIC_RX",
    "TOPIC_SIGNALS_PREFIX",
    "TOPIC_STATS",
    "TOPIC_TX",
    "json_type_of",
    "node_schema",
    "schema_bytes",
    "signals_schema",
    "stats_schema",
    "test_record_schema",
]
