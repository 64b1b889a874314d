"""Stepped landing controllers: INDI on local flow divergences plus touchdown strategy, and a PID baseline.

``make_controller(name, settings)`` builds one by registry name or as ``"module:Class"`` (a user's own class
implementing :class:`~slopeland.controller.base.Controller`). See docs/controller.md.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Mapping, Sequence
from types import ModuleType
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


def _import_module(module_name: str, search_dirs: Sequence[str]) -> ModuleType:
    """Import ``module_name`` from ``sys.path``, else from the first of ``search_dirs`` that has it."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name.split(".")[0] or not search_dirs:
            raise
    added = [d for d in search_dirs if d not in sys.path]
    sys.path[:0] = added
    try:
        return importlib.import_module(module_name)
    finally:
        for d in added:
            sys.path.remove(d)


def _import_class(spec: str, search_dirs: Sequence[str] = ()) -> type:
    module_name, _, class_name = spec.partition(":")
    try:
        module = _import_module(module_name, search_dirs)
    except ImportError as exc:
        where = f"; searched sys.path and {', '.join(search_dirs)}" if search_dirs else ""
        raise ConfigError(f"controller: cannot import module {module_name!r} for {spec!r} ({exc}{where})") from exc
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise ConfigError(f"controller: module {module_name!r} has no class {class_name!r}")
    return cls


def make_controller(name: str, settings: Mapping[str, Any], search_dirs: Sequence[str] = ()) -> Controller:
    """A configured controller: a registry name (``"indi"``, ``"pid"``, ``"indi-soft"``) or ``"module:Class"``.

    A ``module:Class`` module is imported from ``sys.path``, else from ``search_dirs`` (the runner passes the
    working directory and the scenario file's folder), so a user's controller file needs no PYTHONPATH.
    """
    if ":" in name:
        cls = _import_class(name, search_dirs)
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
