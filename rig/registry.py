"""Model registry: short names -> ``module:Class``, imported lazily, extensible by entry points.

A rig config names a node's model either by a registered short name (``emfs.fuel_metering``) or by
an import path (``my_pkg.models:Pump``). Third-party packages add names through the entry-point
group ``rig.models``.
"""

from __future__ import annotations

import importlib
from functools import cache
from importlib.metadata import entry_points

from rig.errors import ConfigError

BUILTIN_MODELS: dict[str, str] = {
    "profile": "rig.nodes:Profile",
    "emfs.fuel_metering": "plant_models.emfs.fuel_metering:FuelMeteringSystem",
    "decu.fuel_flow": "controllers.decu.fuel_flow:FuelFlowController",
    "decu": "controllers.decu.decu:DECU",
    "emfs.plant": "plant_models.emfs.emfs:EMFSPlant",
    "fhev.powertrain": "plant_models.fhev.powertrain:Powertrain",
    "vcu.engine_start": "controllers.vcu.engine_start:EngineStartVCU",
    "fhev.engine": "plant_models.fhev.engine:Engine",
    "fhev.isg": "plant_models.fhev.isg:ISG",
    "fhev.hydraulics": "plant_models.fhev.hydraulics:ClutchHydraulics",
    "fhev.driveline": "plant_models.fhev.driveline:Driveline",
}

ENTRY_POINT_GROUP = "rig.models"


@cache
def _entry_point_models() -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def known_models() -> dict[str, str]:
    return {**_entry_point_models(), **BUILTIN_MODELS}


def resolve_model(name: str, where: str) -> type:
    """The model class named ``name`` (short name or ``module:Class``); ``where`` prefixes errors."""
    target = known_models().get(name, name)
    if ":" not in target:
        raise ConfigError(
            f'{where}: unknown model "{name}" (known: {", ".join(sorted(known_models()))}; or use "module:Class").'
        )
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f'{where}: cannot import model module "{module_name}": {exc}.') from None
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise ConfigError(f'{where}: module "{module_name}" has no class "{attr}".')
    return cls
