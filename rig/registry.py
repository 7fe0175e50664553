"""Model registry: short names -> ``module:Class``, imported lazily, registered by entry points.

A rig config names a node's model either by a registered short name (``emfs.fuel_metering``) or by
an import path (``my_pkg.models:Pump``). Every short name but one comes from the entry-point group
``rig.models`` of an installed distribution; this project's own models are registered there by its
pyproject.toml exactly as a third-party package registers its own, so the runtime names no
application package. The one built-in name is the rig's own stimulus node ``profile``
(:class:`rig.nodes.Profile`): it is part of the runtime, so it works without any distribution
metadata (a checkout on ``PYTHONPATH``) and no distribution can take the name over.

A short name registered twice (by two distributions, or by one and the rig) is an error naming
both, raised when a config uses the name or when :func:`known_models` lists the names.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cache
from importlib.metadata import entry_points
from typing import Final

from rig.errors import ConfigError

ENTRY_POINT_GROUP: Final = "rig.models"

#: the runtime's own nodes (not an application package)
RIG_MODELS: Final[dict[str, str]] = {"profile": "rig.nodes:Profile"}

#: the provider named for :data:`RIG_MODELS` in a duplicate-name error
RIG_PROVIDER: Final = "the rig (built in)"


@dataclass(frozen=True)
class Registration:
    """One short name's target and who registered it (a distribution's name, or the rig)."""

    name: str
    target: str  # "module:Class"
    provider: str


@cache
def registrations() -> dict[str, tuple[Registration, ...]]:
    """Every registration of every short name, built-in first, then by distribution name."""
    found: dict[str, list[Registration]] = {
        name: [Registration(name, target, RIG_PROVIDER)] for name, target in RIG_MODELS.items()
    }
    eps = sorted(
        entry_points(group=ENTRY_POINT_GROUP),
        key=lambda ep: (ep.name, ep.dist.name if ep.dist is not None else ""),
    )
    for ep in eps:
        provider = f'distribution "{ep.dist.name}"' if ep.dist is not None else "an entry point"
        found.setdefault(ep.name, []).append(Registration(ep.name, ep.value, provider))
    return {name: tuple(regs) for name, regs in found.items()}


def _duplicate_error(where: str, regs: tuple[Registration, ...]) -> ConfigError:
    both = " and ".join(f"{r.provider} ({r.target})" for r in regs)
    return ConfigError(
        f'{where}: model "{regs[0].name}" is registered {len(regs)} times, by {both}; '
        f'uninstall one or name the class as "module:Class".'
    )


def known_models() -> dict[str, str]:
    """Short name -> ``module:Class`` of every registered model; ConfigError on a duplicate."""
    out: dict[str, str] = {}
    for name, regs in sorted(registrations().items()):
        if len(regs) > 1:
            raise _duplicate_error(f'entry points "{ENTRY_POINT_GROUP}"', regs)
        out[name] = regs[0].target
    return out


def resolve_model(name: str, where: str) -> type:
    """The model class named ``name`` (short name or ``module:Class``); ``where`` prefixes errors."""
    regs = registrations().get(name)
    if regs is not None and len(regs) > 1:
        raise _duplicate_error(where, regs)
    target = regs[0].target if regs else name
    if ":" not in target:
        raise ConfigError(
            f'{where}: unknown model "{name}" (known: {", ".join(sorted(registrations()))}; or use "module:Class").'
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
