"""Output folders: one owner at a time (an flock the OS releases, also on SIGKILL), names that stay inside, no
write through a link, the root and the home folder refused, and the manifest: only what slopeland wrote is
ever deleted, a file of someone else where a run writes is refused unless --overwrite (issue 20)."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from slopeland.errors import ConfigError
from slopeland.verification.outdir import (
    LOCK_NAME,
    ensure_folder,
    holder_of,
    inside,
    owned_folder,
    prepare_file,
    prepare_folder,
    replacing,
    write_text,
)
from slopeland.verification.reports.manifest import MANIFEST_NAME, OutputFolder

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
    assert holder_of(folder) is None and not folder.exists()  # released: the lock removed, the new folder with it
    folder.mkdir()
    with owned_folder(folder, command="third run"):
        assert holder_of(folder)["command"] == "third run"
    assert sorted(folder.iterdir()) == []  # the lock file does not outlive its run; a folder given stays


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


# ------------------------------------------------------------------------------------------------ links
def _victim(tmp_path):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "precious.txt").write_text("the user's own words")
    return victim, victim / "precious.txt"


def test_a_link_at_the_target_is_replaced_never_followed(tmp_path):
    _, precious = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").symlink_to(precious)
    write_text(out / "report.html", "<html>report</html>")
    assert precious.read_text() == "the user's own words"
    assert not (out / "report.html").is_symlink() and (out / "report.html").read_text() == "<html>report</html>"
    assert sorted(p.name for p in out.iterdir()) == ["report.html"]  # no temporary file left


def test_a_failed_write_leaves_the_old_file_and_no_temporary_file(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("old")
    with pytest.raises(ZeroDivisionError), replacing(target) as tmp:
        tmp.write_text("half")
        1 / 0  # noqa: B018 (the writer fails midway)
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]


def test_a_folder_inside_out_that_is_a_link_is_refused(tmp_path):
    victim, _ = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "traces").symlink_to(victim, target_is_directory=True)
    with pytest.raises(ConfigError, match=r"out/traces: is a symbolic link \(or lies under one\); slopeland does "
                       r"not write through links"):  # fmt: skip
        write_text(out / "traces" / "x.parquet", "data")
    with pytest.raises(ConfigError, match="symbolic link"):
        ensure_folder(out / "traces" / "deeper")
    assert sorted(p.name for p in victim.iterdir()) == ["precious.txt"]


def test_a_linked_lock_is_refused_and_its_target_not_truncated(tmp_path):
    _, precious = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).symlink_to(precious)
    with pytest.raises(ConfigError, match=rf"{LOCK_NAME}: is a symbolic link; slopeland does not write through"), \
            owned_folder(out, command="verify"):  # fmt: skip
        pass  # pragma: no cover
    assert precious.read_text() == "the user's own words" and (out / LOCK_NAME).is_symlink()
    (out / LOCK_NAME).unlink()
    os.mkfifo(out / LOCK_NAME)
    with pytest.raises(ConfigError, match=rf"{LOCK_NAME}: not a regular file"), owned_folder(out, command="verify"):
        pass  # pragma: no cover


def test_out_given_as_a_link_is_resolved_and_the_real_folder_locked(tmp_path):
    real = tmp_path / "data" / "mine"
    real.mkdir(parents=True)
    (tmp_path / "shortcut").symlink_to(real, target_is_directory=True)
    with owned_folder(tmp_path / "shortcut", command="verify") as folder:
        assert folder == real and (real / LOCK_NAME).is_file() and not (tmp_path / LOCK_NAME).exists()
    assert list(real.iterdir()) == []


@pytest.mark.parametrize("where", ["root", "home"])
def test_the_root_and_the_home_folder_are_never_output_folders(tmp_path, monkeypatch, where):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    target = Path("/") if where == "root" else home
    before = sorted(os.listdir(target))
    label = "the file-system root" if where == "root" else "your home folder"
    with pytest.raises(ConfigError, match=rf"--out {target}: is {label}; give a folder of its own"), \
            owned_folder(target, command="verify"):  # fmt: skip
        pass  # pragma: no cover
    with pytest.raises(ConfigError, match=label):
        prepare_folder(f"{target}/.")
    assert sorted(os.listdir(target)) == before


def test_a_refused_run_leaves_no_lock_and_no_folder_it_made(tmp_path):
    with owned_folder(tmp_path / "held", command="first") as held, \
            pytest.raises(ConfigError, match="in use by"), owned_folder(held, command="second"):  # fmt: skip
        pass  # pragma: no cover
    assert not (tmp_path / "held").exists()
    with pytest.raises(RuntimeError), owned_folder(tmp_path / "new", command="refused later"):
        raise RuntimeError("refused after locking")
    assert not (tmp_path / "new").exists()
    (tmp_path / "given").mkdir()
    (tmp_path / "given" / "thesis.tex").write_text("x")
    with pytest.raises(RuntimeError), owned_folder(tmp_path / "given", command="refused later"):
        raise RuntimeError("refused after locking")
    assert sorted(p.name for p in (tmp_path / "given").iterdir()) == ["thesis.tex"]


def test_a_device_or_fifo_is_never_a_file_to_write(tmp_path):
    os.mkfifo(tmp_path / "fifo.rrd")
    for path in ("/dev/full", "/dev/null", tmp_path / "fifo.rrd"):
        with pytest.raises(ConfigError, match=r"--rrd .*: not a regular file \(a device, FIFO or socket is never"):
            prepare_file(path, "--rrd")
    (tmp_path / "link.rrd").symlink_to("/dev/full")
    assert prepare_file(tmp_path / "link.rrd", "--rrd") == tmp_path / "link.rrd"  # a link is replaced, not followed


# ------------------------------------------------------------------------------------------------ the manifest
def _user_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for name, text in (("compare.html", "my comparison"), ("compare.json", "{}"), ("thesis.tex", "x")):
        (out / name).write_text(text)
    return out


def test_a_plan_never_deletes_a_file_it_did_not_write(tmp_path):
    """A run killed after planning (with --overwrite, so it planned over the user's compare.*) and the next run:
    the user's files, planned but never written, are not slopeland's and stay."""
    out = _user_folder(tmp_path)
    killed = OutputFolder.open(out, overwrite=True)
    killed.claim(["results.json", "compare.json", "compare.html", "traces/a.parquet"], survey=True)
    (out / "traces").mkdir()
    (out / "traces" / "a.parquet").write_text("written before the kill")  # by a worker; never recorded
    assert json.loads((out / MANIFEST_NAME).read_text())["planned"] == ["results.json", "traces/a.parquet"]
    rerun = OutputFolder.open(out, overwrite=True)
    rerun.clear()
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "compare.html",
        "compare.json",
        MANIFEST_NAME,
        "thesis.tex",
    ]  # fmt: skip (the killed run's trace went)
    assert (out / "compare.html").read_text() == "my comparison"


def test_same_named_files_are_refused_listed_unless_overwrite_and_then_only_they_are_replaced(tmp_path, capsys):
    out = _user_folder(tmp_path)
    with pytest.raises(
        ConfigError,
        match=r"holds 2 file\(s\) slopeland did not write where this run writes: "
        r"compare\.html, compare\.json; move them, choose another --out or pass --overwrite",
    ):
        OutputFolder.open(out).claim(["compare.json", "compare.html"])
    folder = OutputFolder.open(out, overwrite=True)
    folder.claim(["compare.json", "compare.html"])
    assert "replacing 2 file(s) slopeland did not write: compare.html, compare.json" in capsys.readouterr().err
    write_text(out / "compare.json", "[1]")
    folder.record(["compare.json"])
    assert json.loads((out / MANIFEST_NAME).read_text())["written"] == ["compare.json"]
    assert (out / "thesis.tex").read_text() == "x" and (out / "compare.html").read_text() == "my comparison"


@pytest.mark.parametrize(
    ("content", "message"),
    [('{"format": "other/9", "written": []}', r"not a slopeland output manifest \(format 'other/9'\)"),
     ('{"format": "slopeland-outputs/2", "written": [1]}', r"written: must be a list of file names"),
     ("[" * 100 + "]" * 100, r"outputs\.json: nested deeper than 64 levels"),
     ("{", r"outputs\.json: not valid JSON")],
    ids=["format", "types", "nesting", "syntax"],
)  # fmt: skip
def test_a_bad_manifest_is_one_error(tmp_path, content, message):
    (tmp_path / MANIFEST_NAME).write_text(content)
    with pytest.raises(ConfigError, match=message):
        OutputFolder.open(tmp_path)


def test_a_first_format_manifest_is_a_plan_of_unknown_state(tmp_path):
    (tmp_path / "results.json").write_text("theirs or ours?")
    (tmp_path / MANIFEST_NAME).write_text('{"format": "slopeland-outputs/1", "files": ["results.json"]}')
    folder = OutputFolder.open(tmp_path)
    folder.clear()
    assert (tmp_path / "results.json").read_text() == "theirs or ours?"
    with pytest.raises(ConfigError, match=r"did not write where this run writes: results\.json"):
        folder.claim(["results.json"])


@pytest.mark.parametrize(
    ("code", "reason"),
    [(errno.ENOSPC, r"the disk is full \(No space left on device\)"),
     (errno.EFBIG, r"a file-size limit was reached \(ulimit -f\) \(File too large\)"),
     (errno.EDQUOT, r"the disk quota is exhausted \(Disk quota exceeded\)")],
    ids=["ENOSPC", "EFBIG", "EDQUOT"],
)  # fmt: skip
def test_a_full_disk_is_one_error_naming_the_folder_and_the_old_file_stays(tmp_path, code, reason):
    """What a writer raises when the disk fills (a pyarrow, matplotlib or plain write): one OutputError naming the
    folder, the file it would have replaced untouched. (A real file-size limit: tests/test_hostile.py.)"""
    from slopeland.errors import OutputError

    (tmp_path / "results.json").write_text("the last complete results")
    with pytest.raises(OutputError, match=rf"^{tmp_path}: cannot write: {reason}$"), \
            replacing(tmp_path / "results.json") as tmp:  # fmt: skip
        tmp.write_text("half")
        raise OSError(code, os.strerror(code))
    assert (tmp_path / "results.json").read_text() == "the last complete results"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]
