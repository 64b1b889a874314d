"""Stepped landing controllers: INDI on local flow divergences plus touchdown strategy, and a PID baseline.

``make_controller(name, settings)`` builds one by registry name or as ``"module:Class"`` (a user's own class
implementing :class:`~slopeland.controller.base.Controller`). See docs/controller.md.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import sys
from collections.abc import Callable, Mapping, Sequence
from types import ModuleType
from typing import Any

from slopeland.errors import ConfigError, ended_by, foreign_exit

from .base import Controller, Measurements
from .config import CommonConfig, IndiConfig, IndiFlowConfig, IndiSoftConfig, PidConfig
from .indi import IndiController
from .indi_flow import IndiFlowController
from .indi_soft import IndiSoftController
from .pid import PidController

__all__ = [
    "CONTROLLERS",
    "CommonConfig",
    "Controller",
    "IndiConfig",
    "IndiController",
    "IndiFlowConfig",
    "IndiFlowController",
    "IndiSoftConfig",
    "IndiSoftController",
    "Measurements",
    "PidConfig",
    "PidController",
    "check_name",
    "make_controller",
]

CONTROLLERS: dict[str, type[Controller]] = {
    "indi": IndiController,
    "pid": PidController,
    "indi-soft": IndiSoftController,
    "indi-flow": IndiFlowController,
}


def _import_module(module_name: str, search_dirs: Sequence[str]) -> ModuleType:
    """Import ``module_name`` from ``sys.path``, else from the first of ``search_dirs`` that has it, writing no
    bytecode cache: Python's default would leave ``__pycache__/<module>.pyc`` beside the user's file, a write
    outside the run's output folder."""
    no_bytecode, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        return _import_from(module_name, search_dirs)
    finally:
        sys.dont_write_bytecode = no_bytecode


def _import_from(module_name: str, search_dirs: Sequence[str]) -> ModuleType:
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


def check_name(name: str, search_dirs: Sequence[str] = ()) -> None:
    """Raise ConfigError unless ``name`` is a registry name or ``module:Class`` with a dotted module name and a
    class name whose top-level module exists on ``sys.path`` or in ``search_dirs``. Nothing is imported: the
    module is looked for, never run."""
    if ":" not in name:
        if name not in CONTROLLERS:
            raise ConfigError(
                f"controller: unknown controller {name!r} (known: {', '.join(CONTROLLERS)}, or 'module:Class')"
            )
        return
    module_name, _, class_name = name.partition(":")
    if not all(part.isidentifier() for part in module_name.split(".")) or not class_name.isidentifier():
        raise ConfigError(f"controller: {name!r} is not 'module:Class' (a dotted module name, a colon, a class name)")
    top = module_name.split(".")[0]
    found = top in sys.modules or top in sys.builtin_module_names
    if not found and importlib.machinery.PathFinder.find_spec(top, [*sys.path, *search_dirs]) is None:
        where = f"sys.path and {', '.join(search_dirs)}" if search_dirs else "sys.path"
        raise ConfigError(f"controller: cannot import module {module_name!r} for {name!r} (no module named {top!r} "
                          f"in {where})")  # fmt: skip


def _import_class(spec: str, search_dirs: Sequence[str] = ()) -> type:
    module_name, _, class_name = spec.partition(":")
    try:
        module = _import_module(module_name, search_dirs)
    except ImportError as exc:
        where = f"; searched sys.path and {', '.join(search_dirs)}" if search_dirs else ""
        raise ConfigError(f"controller: cannot import module {module_name!r} for {spec!r} ({exc}{where})") from exc
    except Exception as exc:  # the module's own code failed
        raise ConfigError(f"controller: importing {module_name!r} for {spec!r} {ended_by(exc)}") from None
    except BaseException as exc:
        if not foreign_exit(exc):
            raise
        raise ConfigError(f"controller {spec!r} {ended_by(exc)} at import") from None
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise ConfigError(f"controller: module {module_name!r} has no class {class_name!r}")
    return cls


def make_controller(name: str, settings: Mapping[str, Any], search_dirs: Sequence[str] = (),
                    phase: Callable[[str], None] | None = None) -> Controller:  # fmt: skip
    """A configured controller: a registry name (``"indi"``, ``"pid"``, ``"indi-soft"``) or ``"module:Class"``.

    A ``module:Class`` module is imported from ``sys.path``, else from ``search_dirs`` (the runner passes the
    working directory and the scenario file's folder), so a user's controller file needs no PYTHONPATH.
    ``phase`` is told what happens next (``"at import"``, ``"during construction"``, ``"in configure()"``): a
    supervised worker names it when the user's code kills it. However the user's code ends (an exception,
    ``sys.exit``, a ``KeyboardInterrupt`` of its own), it is one ConfigError naming the controller.
    """
    check_name(name, search_dirs)
    mark = phase or (lambda when: None)
    mark("at import")
    cls = _import_class(name, search_dirs) if ":" in name else CONTROLLERS[name]
    mark("during construction")
    controller = _call_user(name, "()", "during construction", cls)
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: {name!r} does not implement the Controller protocol")
    mark("in configure()")
    _call_user(name, ".configure()", "in configure()", controller.configure, settings)
    return controller


def _call_user(name: str, call: str, when: str, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` of a controller; its failure (also ``sys.exit``) is the controller's, named."""
    try:
        return fn(*args)
    except ConfigError:
        raise
    except Exception as exc:  # a user's class: its failure is a bad controller, named, not a traceback
        raise ConfigError(f"controller: {name!r}{call} raised {type(exc).__name__}: {exc}") from None
    except BaseException as exc:
        if not foreign_exit(exc):
            raise
        raise ConfigError(f"controller {name!r} {ended_by(exc)} {when}") from None
