"""Name -> class registries (forecasters, graphs, kernels, actions, observations)."""

from __future__ import annotations

import difflib
from collections.abc import Callable
from typing import Any, TypeVar

from crowdnav_geo.errors import ConfigError

C = TypeVar("C", bound=type)


def registering(registry: dict[str, Any], name: str) -> Callable[[C], C]:
    """Class decorator: set ``cls.name = name`` and store the class in ``registry``."""

    def decorator(cls: C) -> C:
        cls.name = name  # type: ignore[attr-defined]
        registry[name] = cls
        return cls

    return decorator


def lookup(kind: str, name: str, registry: dict[str, Any]) -> Any:
    """Return ``registry[name]``; else a ConfigError naming the kind, a close match, all names."""
    if name not in registry:
        close = difflib.get_close_matches(name, list(registry), n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"unknown {kind} {name!r}.{hint} Valid: {', '.join(sorted(registry))}")
    return registry[name]
