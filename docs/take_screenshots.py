"""Take the screenshots in docs/images/ from real runs: the verify report, a campaign report, a compare page (two
controllers, signal overlays) and a Rerun recording in the real viewer (headless, software Vulkan).

Run from the repository: ``.venv/bin/python docs/take_screenshots.py`` (about a minute; needs Debian's
``chromium`` and ``mesa-vulkan-drivers``, as ``make system-deps`` installs them). Each picture is checked not to be
blank (enough distinct colours and contrast) before it replaces the one in docs/images/; the command exits 1
naming a blank one.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
IMAGES = HERE / "images"
SLOPELAND = [sys.executable, "-m", "slopeland.verification.cli"]
PAGE_PX = (1400, 1100)
VIEWER_PX = (1920, 1080)
"""The viewer's window: wide enough for every panel title of the blueprint in full."""
SET = """[defaults]
setpoint_per_s = -0.2
h0_m = 6.0
controller = {{ name = "indi"{gain} }}
[[scenario]]
id = "flat"
[[scenario]]
id = "slope10"
slope_deg = 10.0
"""


def run(*args: str | Path) -> None:
    done = subprocess.run([*SLOPELAND, *map(str, args)], capture_output=True, text=True)
    if done.returncode not in (0, 1):
        raise SystemExit(f"slopeland {' '.join(map(str, args))} failed: {done.stderr.strip()}")


def page_shot(page: Path, out: Path, work: Path) -> Path:
    """A headless Chromium screenshot of ``page`` at :data:`PAGE_PX`."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no chromium: `make system-deps`")
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                    f"--user-data-dir={work / 'chromium'}", f"--window-size={PAGE_PX[0]},{PAGE_PX[1]}",
                    "--virtual-time-budget=5000", f"--screenshot={out}", page.as_uri()],
                   capture_output=True, timeout=120, check=True)  # fmt: skip
    return out


def viewer_shot(recording: Path, at_s: float, out: Path) -> Path:
    """The real Rerun viewer, headless, showing ``recording`` at ``at_s`` of sim_time (``slopeland view --at``)."""
    import time

    from slopeland.verification.recording.viewer import open_at

    os.environ.setdefault("WGPU_BACKEND", "vulkan")
    client = open_at([recording], at_s, headless=True)
    try:
        time.sleep(3.0)  # (the viewer draws the chunks it loaded after open returned)
        client.save_screenshot(str(out))
    finally:
        client.quit()
    return out


def check_not_blank(path: Path) -> None:
    """Refuse a picture of (almost) one colour: a blank page, a viewer that drew nothing."""
    pixels = np.asarray(Image.open(path).convert("RGB"))
    colours = len(np.unique(pixels.reshape(-1, 3)[::7], axis=0))
    if colours < 200 or float(pixels.std()) < 20.0:
        raise SystemExit(f"{path}: looks blank ({colours} colours, contrast {pixels.std():.1f})")


def main() -> int:
    IMAGES.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="slopeland-shots-") as tmp:
        work = Path(tmp)
        run("verify", "--out", work / "verify")
        run("campaign", "dispersed", "--samples", "60", "--out", work / "campaign")
        for side, gain in (("base", ""), ("new", ", k1_per_s = 3.0")):
            (work / f"{side}.toml").write_text(SET.format(gain=gain))
            run("verify", "--scenarios", work / f"{side}.toml", "--out", work / side, "--no-plots", "--no-rrd")
        run("compare", work / "base" / "results.json", work / "new" / "results.json", "--out", work / "compare")
        shots = [
            page_shot(work / "verify" / "report.html", work / "report.png", work),
            page_shot(work / "campaign" / "campaign.html", work / "campaign.png", work),
            page_shot(work / "compare" / "compare.html", work / "compare.png", work),
            viewer_shot(work / "verify" / "recordings" / "paper-slope20-indi.rrd", 13.0, work / "recording.png"),
        ]
        for shot in shots:
            check_not_blank(shot)
        for shot in shots:
            shutil.copy(shot, IMAGES / shot.name)
            print(f"wrote {IMAGES / shot.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
