"""Output folders: one owner at a time (an flock the OS releases, also on SIGKILL), names that stay inside."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from slopeland.errors import ConfigError
from slopeland.verification.outdir import LOCK_NAME, holder_of, inside, owned_folder, prepare_file, prepare_folder

HOLDER = textwrap.dedent(
    """
    import sys, time
    from slopeland.verification.outdir import owned_folder
    with owned_folder(sys.argv[1], command="slopeland verify --out x"):
        print("locked", flush=True)
        time.sleep(120)
    """
)


def test_a_second_owner_is_refused_with_the_holder_named(tmp_path):
    with owned_folder(tmp_path / "out", command="first run") as folder:
        holder = holder_of(folder)
        assert holder["pid"] == os.getpid() and holder["command"] == "first run"
        with (
            pytest.raises(
                ConfigError,
                match=rf"in use by another slopeland run \(pid {os.getpid()}, 'first run', "
                r"started \d{4}-\d\d-\d\d \d\d:\d\d:\d\d\); wait for it to finish or choose another --out",
            ),
            owned_folder(folder, command="second run"),
        ):
            pass  # pragma: no cover
    assert holder_of(folder) is None  # released: the lock file is emptied, not removed
    with owned_folder(folder, command="third run"):
        assert holder_of(folder)["command"] == "third run"
    assert (folder / LOCK_NAME).is_file()


def test_the_lock_of_a_sigkilled_holder_is_released_by_the_os(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(ConfigError, match=rf"pid {proc.pid}, 'slopeland verify --out x'"), owned_folder(out, "me"):
            pass  # pragma: no cover
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.stdout.close()
    assert json.loads((out / LOCK_NAME).read_text())["pid"] == proc.pid  # the dead holder's note is still there
    with owned_folder(out, command="me") as folder:  # ... but its lock died with it
        assert holder_of(folder)["pid"] == os.getpid()


def test_a_file_where_a_folder_should_be_is_one_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match=r"--out .*file: exists and is not a folder"):
        prepare_folder(tmp_path / "file")
    with pytest.raises(ConfigError, match=r"--out .*file/sub: cannot create the folder"):
        prepare_folder(tmp_path / "file" / "sub")
    with pytest.raises(ConfigError, match=r"--rrd .*: is a folder; give a file name"):
        prepare_file(tmp_path, "--rrd")
    assert prepare_file(tmp_path / "new" / "a.rrd", "--rrd") == tmp_path / "new" / "a.rrd"
    assert (tmp_path / "new").is_dir()


@pytest.mark.parametrize("name", ["..", ".", "", "../x.parquet", "/tmp/x.parquet", "a/b.parquet", "x\0.parquet"])
def test_names_that_would_leave_the_folder_are_refused(tmp_path, name):
    with pytest.raises(ConfigError, match="not a file name inside"):
        inside(tmp_path, "traces", name)


def test_plain_names_join_the_folder(tmp_path):
    assert inside(tmp_path, "traces", "flat-indi.parquet") == tmp_path / "traces" / "flat-indi.parquet"
    assert inside(tmp_path, "recordings", "..x.rrd").parent == tmp_path / "recordings"
