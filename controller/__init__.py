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
from .config import CommonConfig, IndiConfig, IndiSoftConfig, PidConfig
from .indi import IndiController
from .indi_soft import IndiSoftController
from .pid import PidController

__all__ = [
    "CONTROLLERS",
    "CommonConfig",
    "Controller",
    "IndiConfig",
    "IndiController",
    "IndiSoftConfig",
    "IndiSoftController",
    "Measurements",
    "PidConfig",
    "PidController",
    "make_controller",
]

CONTROLLERS: dict[str, type[Controller]] = {
    "indi": IndiController,
    "pid": PidController,
    "indi-soft": IndiSoftController,
}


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
    """A configured controller: a registry name (``"indi"``, ``"pid"``, ``"indi-soft"``) or ``"module:Class"``."""
    if ":" in name:
        cls = _import_class(name)
    elif name in CONTROLLERS:
        cls = CONTROLLERS[name]
    else:
        raise ConfigError(
            f"controller: unknown controller {name!r} (known: {', '.join(CONTROLLERS)}, or 'module:Class')"
        )
    controller = cls()
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: {name!r} does not implement the Controller protocol")
    controller.configure(settings)
    return controller
