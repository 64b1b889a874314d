"""Stepped landing controllers: INDI on local flow divergences plus touchdown strategy, and a PID baseline.

``make_controller(name, settings)`` builds one by registry name or as ``"module:Class"`` (a user's own class
implementing :class:`~slopeland.controller.base.Controller`). See docs/controller.md.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from slopeland.errors import ConfigError

from .base import Controller, Measurements
from .config import CommonConfig, IndiConfig, PidConfig
from .indi import IndiController
from .pid import PidController

__all__ = [
    "CONTROLLERS",
    "CommonConfig",
    "Controller",
    "IndiConfig",
    "IndiController",
    "Measurements",
    "PidConfig",
    "PidController",
    "make_controller",
]

CONTROLLERS: dict[str, type[Controller]] = {"indi": IndiController, "pid": PidController}


def _import_class(spec: str) -> type:
    module_name, _, class_name = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"controller: cannot import module {module_name!r} for {spec!r} ({exc})") from exc
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise ConfigError(f"controller: module {module_name!r} has no class {class_name!r}")
    return cls


def make_controller(name: str, settings: Mapping[str, Any]) -> Controller:
    """A configured controller: a registry name (``"indi"``, ``"pid"``) or ``"module:Class"``."""
    if ":" in name:
        cls = _import_class(name)
    elif name in CONTROLLERS:
        cls = CONTROLLERS[name]
    else:
        raise ConfigError(
            f"controller: unknown controller {name!r} (known: {', '.join(CONTROLLERS)}, or 'module:Class')"
        )
    try:
        controller = cls()
    except Exception as exc:  # a user's class: its failure is a bad controller, named, not a traceback
        raise ConfigError(f"controller: {name!r}() raised {type(exc).__name__}: {exc}") from None
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: {name!r} does not implement the Controller protocol")
    try:
        controller.configure(settings)
    except ConfigError:
        raise
    except Exception as exc:
        raise ConfigError(f"controller: {name!r}.configure() raised {type(exc).__name__}: {exc}") from None
    return controller
