"""The code's shape, measured: stage subpackages with one-way dependencies, short functions, no private imports.

- ``verification/`` holds at most 10 modules at its top level; the rest live in stage subpackages.
- Dependencies point one way (function-level imports included): utilities <- cosim <- monitors <-
  reports / recording <- engine <- campaign / paper <- the commands (run, verify, falsify) <- cli; siblings
  of one level do not import each other.
- No function is longer than 60 lines (``end_lineno - lineno + 1``, docstring included).
- No module imports a private name (``_x``) of another module, or reads one off an imported module.
- Nothing but the engine (``verification/engine``) and the one supervision helper of a single flight or probe
  (``supervise_one``) hands work to the executors; each command module is under 200 lines; no option field is
  declared in more than one options class.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = {"controller": "slopeland.controller", "verification": "slopeland.verification",
            "fmus": "slopeland.fmus", "slopeland": "slopeland"}  # fmt: skip
MAX_FUNCTION_LINES = 60
MAX_TOP_LEVEL_MODULES = 10

#: Stage of each part of slopeland.verification; a module may import only parts of a lower stage (or its own part).
STAGES: dict[str, int] = {
    "jsondata": 0,
    "validation": 0,
    "executors": 0,
    "progress": 0,
    "outdir": 0,
    "options": 0,
    "cosim": 1,
    "monitors": 2,
    "reports": 3,
    "recording": 3,
    "engine": 4,
    "campaign": 5,
    "paper": 5,
    "falsify": 6,
    "run": 6,
    "verify": 6,
    "compare": 6,
    "cli": 7,
}


def _modules() -> list[tuple[str, Path]]:
    """(dotted module name, path) of every project module."""
    out = []
    for folder, package in PACKAGES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out.append((".".join([package, *parts]), path))
    return out


MODULES = _modules()


def _imports(tree: ast.AST, module: str, is_package: bool = False) -> list[tuple[str, list[str], int]]:
    """(imported module, imported names, line) for every import statement, wherever it is in the module;
    relative imports resolved from the module's package (``module`` itself for a package's ``__init__``)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module != "__future__":
            base = node.module or ""
            if node.level:
                package = module.split(".") if is_package else module.split(".")[:-1]
                parent = package[: len(package) - node.level + 1]
                base = ".".join([*parent, *([base] if base else [])])
            found.append((base, [alias.name for alias in node.names], node.lineno))
    return found


def _part(module: str) -> str | None:
    """The slopeland.verification part (top-level module or subpackage) a module belongs to."""
    prefix = "slopeland.verification."
    return module[len(prefix) :].split(".")[0] if module.startswith(prefix) else None


def test_verification_top_level_is_a_handful_of_modules() -> None:
    top = sorted(p.name for p in (REPO / "verification").glob("*.py") if p.name != "__init__.py")
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top
    assert set(p.removesuffix(".py") for p in top) <= set(STAGES), "every top-level module has a stage"
    subpackages = {p.name for p in (REPO / "verification").iterdir() if (p / "__init__.py").is_file()}
    assert subpackages <= set(STAGES), subpackages


@pytest.mark.parametrize(
    ("module", "path"), [m for m in MODULES if _part(m[0])], ids=[m[0] for m in MODULES if _part(m[0])]
)
def test_dependencies_point_one_way(module: str, path: Path) -> None:
    own = _part(module)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for imported, names, line in _imports(tree, module, path.name == "__init__.py"):
        targets = [imported] if _part(imported) else [f"{imported}.{n}" for n in names if _part(f"{imported}.{n}")]
        for target in targets:
            part = _part(target)
            if part is None or part == own:
                continue
            assert STAGES[part] < STAGES[own], f"{path.name}:{line}: {own} (stage {STAGES[own]}) imports {part}"


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m[0] for m in MODULES])
def test_no_function_over_60_lines(module: str, path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    long = [
        f"{node.name} ({node.end_lineno - node.lineno + 1} lines, line {node.lineno})"
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, f"{path.relative_to(REPO)}: {', '.join(long)}"


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m[0] for m in MODULES])
def test_no_private_name_of_another_module_is_used(module: str, path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    problems = [f"line {line}: from {imported} import {n}"
                for imported, names, line in _imports(tree, module, path.name == "__init__.py")
                for n in names if _private(n)]  # fmt: skip
    aliases = {alias.asname or alias.name.split(".")[0] for node in ast.walk(tree)
               if isinstance(node, ast.Import) for alias in node.names}  # fmt: skip
    aliases |= {alias.asname or alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and (node.level or (node.module or "").startswith("slopeland")) for alias in node.names}  # fmt: skip
    problems += [
        f"line {node.lineno}: {node.value.id}.{node.attr}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
        and _private(node.attr)
    ]  # fmt: skip
    assert not problems, f"{path.relative_to(REPO)}: {'; '.join(problems)}"


EXECUTOR_WORK = {"PebbleExecutor", "DaskExecutor", "SerialExecutor", "make_executor", "supervise", "run_item"}
"""What hands work to the executors; only the engine imports it (``supervise_one`` is the single-flight helper)."""
SUPERVISED = {"slopeland.verification.engine.run", "slopeland.verification.engine.preflight",
              "slopeland.verification.cosim.probe"}  # fmt: skip
"""The modules that supervise one flight or probe in a child (``run``'s flight, the preflight's user controller,
the plant probe)."""


def _executor_users(tree: ast.AST, module: str, is_package: bool = False) -> tuple[set[str], bool]:
    """The executor names ``module`` imports and whether it calls ``<something>.run(`` on an Executor value."""
    names = {n for imported, ns, _ in _imports(tree, module, is_package)
             if imported.startswith("slopeland.verification.executors") for n in ns}  # fmt: skip
    calls = any(isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "run"
                and isinstance(node.func.value, ast.Name) and "executor" in node.func.value.id.lower()
                for node in ast.walk(tree))  # fmt: skip
    return names, calls


def test_only_the_engine_and_the_supervision_helper_use_the_executors() -> None:
    users, supervisors = [], set()
    for module, path in MODULES:
        if _part(module) == "executors":
            continue
        names, calls = _executor_users(ast.parse(path.read_text(encoding="utf-8")), module, path.name == "__init__.py")
        if (names & EXECUTOR_WORK or calls) and module != "slopeland.verification.engine.run":
            users.append(module)
        if "supervise_one" in names:
            supervisors.add(module)
    assert users == [], f"hand work to the executors outside the engine: {users}"
    assert supervisors <= SUPERVISED, f"supervise a single flight outside the known places: {supervisors - SUPERVISED}"


COMMANDS = ["verify.py", "run.py", "campaign/command.py", "falsify/command.py", "paper/command.py", "compare.py"]
MAX_COMMAND_LINES = 200


@pytest.mark.parametrize("name", COMMANDS)
def test_each_command_module_is_under_200_lines(name: str) -> None:
    lines = len((REPO / "verification" / name).read_text(encoding="utf-8").splitlines())
    assert lines < MAX_COMMAND_LINES, f"verification/{name}: {lines} lines (options, plan, engine, reports only)"


def test_no_option_field_is_declared_in_more_than_one_options_class() -> None:
    import dataclasses
    import inspect

    from slopeland.verification.campaign.command import CampaignOptions
    from slopeland.verification.falsify.command import FalsifyOptions
    from slopeland.verification.paper.command import PaperOptions
    from slopeland.verification.run import RunOptions
    from slopeland.verification.verify import VerifyOptions

    classes = {c for leaf in (CampaignOptions, FalsifyOptions, PaperOptions, RunOptions, VerifyOptions)
               for c in leaf.__mro__ if dataclasses.is_dataclass(c)}  # fmt: skip
    declared: dict[str, list[str]] = {}
    for cls in classes:
        for name in inspect.get_annotations(cls):
            declared.setdefault(name, []).append(cls.__name__)
    twice = {name: owners for name, owners in declared.items() if len(owners) > 1}
    assert twice == {}, f"option fields declared in more than one class: {twice}"


def test_the_checks_see_violations(tmp_path: Path) -> None:
    """The measures themselves can fail: a long function, a private import and an upward import are caught."""
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    tree = ast.parse(f"def f():\n{body}\n")
    (node,) = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
    assert node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    imports = _imports(ast.parse("from slopeland.verification.engine import _x\n"), "slopeland.verification.cosim.a")
    assert imports == [("slopeland.verification.engine", ["_x"], 1)] and _private("_x")
    assert STAGES[_part(imports[0][0])] > STAGES["cosim"]
    rel = _imports(ast.parse("from ..monitors import stl\n"), "slopeland.verification.cosim.runner")
    assert rel[0][0] == "slopeland.verification.monitors"
    own = _imports(ast.parse("from .plan import Plan\n"), "slopeland.verification.engine", is_package=True)
    assert own[0][0] == "slopeland.verification.engine.plan"
    up = _imports(ast.parse("from ...controller import base\n"), "slopeland.verification.cosim.runner")
    assert up[0][0] == "slopeland.controller"
    pool = ast.parse("from slopeland.verification.executors import PebbleExecutor\nexecutor.run(f, items)\n")
    names, calls = _executor_users(pool, "slopeland.verification.verify")
    assert names & EXECUTOR_WORK and calls
    assert _executor_users(ast.parse("from ..executors import make_executor\n"), "slopeland.verification.run.x")[0]
