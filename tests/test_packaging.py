"""A non-editable install must carry every module (stage subpackages included), the C sources and the data files."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


pytestmark = pytest.mark.xdist_group("packaging")
"""Under pytest-xdist every test of this file runs on one worker: its module-scoped runs fly once."""


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory: pytest.TempPathFactory) -> set[str]:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(REPO)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = out.glob("slopeland-*.whl")
    with zipfile.ZipFile(wheel) as z:
        return set(z.namelist())


def test_wheel_ships_the_fmu_sources(wheel_names: set[str]) -> None:
    for name in (REPO / "fmus" / "src").iterdir():
        assert f"slopeland/fmus/src/{name.name}" in wheel_names


def test_wheel_ships_the_batched_stepping_shim_source(wheel_names: set[str]) -> None:
    (source,) = (REPO / "verification").rglob("*.c")  # compiled on first use (verification/cosim/batch_step.py)
    assert f"slopeland/verification/{source.relative_to(REPO / 'verification').as_posix()}" in wheel_names


def test_wheel_ships_the_default_requirement_and_scenario_files(wheel_names: set[str]) -> None:
    data = [p for p in (REPO / "requirements").rglob("*.toml")]
    assert data
    for path in data:
        rel = path.relative_to(REPO / "requirements").as_posix()
        assert f"slopeland/requirements/{rel}" in wheel_names


def test_wheel_has_the_console_script_and_every_module(wheel_names: set[str]) -> None:
    assert any(n.endswith("entry_points.txt") for n in wheel_names)
    for folder, package in (("controller", "controller"), ("verification", "verification"), ("fmus", "fmus")):
        for module in (REPO / folder).rglob("*.py"):
            assert f"slopeland/{package}/{module.relative_to(REPO / folder).as_posix()}" in wheel_names
