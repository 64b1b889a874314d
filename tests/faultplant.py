"""Build the FaultLander test plant (tests/fixtures/faultplant) into an FMI 2.0 or 3.0 co-simulation FMU.

FaultLander has the plant contract's own names (binds without a mapping file) and injects a fault chosen by its
mass parameter ``m`` from t = 0.05 s on: fmi2Error (1 <= m < 2), SIGSEGV (2 <= m < 3), a hang (3 <= m < 4; blocked in
pause(), not spinning: it costs the suite no CPU while the time limit runs out),
abort (4 <= m < 5), exit(0) (m >= 5); below 1 kg it is an ordinary planar lander. See faultplant.c.
"""

from __future__ import annotations

from pathlib import Path

from fixture_fmu import build_fixture_fmu

FIXTURE_DIR = Path(__file__).resolve().parent / "fixtures" / "faultplant"
SOURCE = FIXTURE_DIR / "faultplant.c"
MODEL_DESCRIPTION = FIXTURE_DIR / "modelDescription.xml"
MODEL_IDENTIFIER = "FaultLander"

#: Plant mass [kg] selecting each behaviour of FaultLander.
MASS_OK, MASS_FMI_ERROR, MASS_SEGFAULT, MASS_HANG, MASS_ABORT, MASS_EXIT = 0.7, 1.5, 2.5, 3.5, 4.5, 5.5


def build_faultplant(out_dir: Path, fmi_version: int = 2) -> Path:
    """Build ``out_dir/FaultLander.fmu`` (FMI ``fmi_version``); return its path."""
    return build_fixture_fmu(SOURCE, MODEL_DESCRIPTION, MODEL_IDENTIFIER, out_dir, fmi_version=fmi_version)
