"""FMU archives: limits checked from the zip directory, lying headers, zip slip, clear version messages, one
extraction per content shared by the workers of an executor and removed with it (cosim/archive.py)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from hostile_inputs import compressible_member, copy_fmu, declare_size, replace_model_description

from slopeland.errors import FMUError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.archive import (
    MAX_MEMBERS,
    MAX_MODEL_DESCRIPTION_BYTES,
    MAX_UNPACKED_BYTES,
    check_archive,
    extract_shared,
    fmi_version,
)
from slopeland.verification.cosim.mapping import bind_plant
from slopeland.verification.executors import PebbleExecutor, SerialExecutor

MD = "modelDescription.xml"


@pytest.fixture(scope="module")
def fmu2() -> Path:
    return ensure_fmu(2)


def test_defaults_are_the_documented_ones():
    assert (MAX_UNPACKED_BYTES, MAX_MEMBERS, MAX_MODEL_DESCRIPTION_BYTES) == (1024**3, 10_000, 16 * 1024**2)


def test_a_declared_size_past_the_limit_is_refused_before_extraction(fmu2, tmp_path):
    bomb = declare_size(copy_fmu(fmu2, tmp_path / "bomb.fmu"), "sources/lander2d.c", 0xFFFFFF00)  # "4 GiB"
    assert bomb.stat().st_size < 100_000
    with pytest.raises(FMUError, match=r"bomb\.fmu: \d+ bytes uncompressed, more than the limit of 1073741824 "):
        check_archive(bomb)
    with SerialExecutor() as executor, pytest.raises(FMUError, match="bytes uncompressed"):
        _extract_in(executor, bomb)


def test_limits_follow_their_environment_variables(fmu2, monkeypatch):
    bind_plant(fmu2)  # bound once under the default limits (a binding is kept per process): checked again below
    monkeypatch.setenv("SLOPELAND_MAX_FMU_MEMBERS", "3")
    with pytest.raises(FMUError, match=r"6 archive members, more than the limit of 3 \(SLOPELAND_MAX_FMU_MEMBERS\)"):
        bind_plant(fmu2)
    monkeypatch.setenv("SLOPELAND_MAX_FMU_MEMBERS", "many")
    with pytest.raises(ValueError, match="SLOPELAND_MAX_FMU_MEMBERS: must be a positive integer"):
        check_archive(fmu2)
    monkeypatch.delenv("SLOPELAND_MAX_FMU_MEMBERS")
    monkeypatch.setenv("SLOPELAND_MAX_MODEL_DESCRIPTION_BYTES", "1000")
    with zipfile.ZipFile(fmu2) as archive:
        size = archive.getinfo("modelDescription.xml").file_size
    with pytest.raises(FMUError, match=rf"modelDescription.xml is {size} bytes, more than the limit of 1000"):
        bind_plant(fmu2)


def test_an_oversized_model_description_is_refused_unparsed(fmu2, tmp_path):
    big = replace_model_description(fmu2, tmp_path / "big.fmu", b"")
    with zipfile.ZipFile(big) as z:  # drop the empty one, then stream 17 MiB of spaces into a new one
        assert z.getinfo(MD).file_size == 0
    copy_fmu(big, tmp_path / "big2.fmu", lambda n, d: None if n == MD else (n, d))
    compressible_member(tmp_path / "big2.fmu", MD, 17 * 1024**2, b" ")
    assert (tmp_path / "big2.fmu").stat().st_size < 200_000
    with pytest.raises(FMUError, match=f"{MD} is 17825792 bytes, more than the limit of 16777216"):
        bind_plant(tmp_path / "big2.fmu")


def test_a_member_inflating_past_its_declared_size_fails_and_leaves_nothing(fmu2, tmp_path):
    liar = copy_fmu(fmu2, tmp_path / "liar.fmu")
    compressible_member(liar, "resources/zeros.bin", 4 * 1024**2)
    declare_size(liar, "resources/zeros.bin", 1000)  # the directory says 1000 bytes, the stream holds 4 MiB
    check_archive(liar)  # the directory alone looks fine
    with SerialExecutor() as executor:
        scratch = _scratch_of(executor, fmu2)
        with pytest.raises(FMUError, match=r"liar\.fmu: cannot extract FMU: Bad CRC-32"):
            _extract_in(executor, liar)
        assert sorted(p.name for p in scratch.iterdir() if not p.name.startswith(".")) == [
            _extract_in(executor, fmu2).name
        ]


@pytest.mark.parametrize("name", ["../../evil.txt", "/tmp/evil.txt", "a/../../evil.txt", "c:/evil.txt", "a\\b"])
def test_zip_slip_member_names_are_refused(fmu2, tmp_path, name):
    evil = copy_fmu(fmu2, tmp_path / "evil.fmu", extra=[(name, b"x")])
    with pytest.raises(FMUError, match=rf"evil\.fmu: refused archive member {name!r}".replace("\\\\", "\\\\\\\\")):
        check_archive(evil)


@pytest.mark.parametrize(
    ("xml", "message"),
    [
        (
            b"<fmiModelDescription modelName='x'/>",
            r"has no fmiVersion attribute \(root element <fmiModelDescription>\)",
        ),
        (b"<fmiModelDescription fmiVersion='1.0'/>", r"FMI 1\.0 is not supported \(slopeland needs FMI 2\.0 or 3\.0"),
        (b"<fmiModelDescription fmiVersion='2.0'", r"unreadable modelDescription\.xml: "),
    ],
    ids=["missing", "fmi1", "truncated"],
)
def test_fmi_version_problems_have_clear_messages(fmu2, tmp_path, xml, message):
    path = replace_model_description(fmu2, tmp_path / "v.fmu", xml)
    with pytest.raises(FMUError, match=message):
        fmi_version(path)
    with pytest.raises(FMUError, match=message):
        bind_plant(path)


def test_libxml2_errors_come_on_one_line(fmu2, tmp_path):
    huge_text = b"<fmiModelDescription fmiVersion='2.0'><a>" + b"x" * (11 * 1024**2) + b"</a></fmiModelDescription>"
    path = replace_model_description(fmu2, tmp_path / "huge.fmu", huge_text)
    with pytest.raises(FMUError) as caught:
        bind_plant(path)
    assert "unreadable modelDescription.xml" in str(caught.value) and "\n" not in str(caught.value)


def test_a_directory_or_fifo_is_not_an_fmu(tmp_path):
    import os

    (tmp_path / "dir.fmu").mkdir()
    with pytest.raises(FMUError, match=r"dir\.fmu: is a directory, give the \.fmu archive itself"):
        bind_plant(tmp_path / "dir.fmu")
    os.mkfifo(tmp_path / "pipe.fmu")
    with pytest.raises(FMUError, match=r"pipe\.fmu: not a regular file"):
        bind_plant(tmp_path / "pipe.fmu")


def _extract_in(executor, fmu: Path) -> Path:
    (outcome,) = executor.run(extract_shared, [(0, fmu)])
    if outcome.error is not None:
        raise FMUError(outcome.error)
    return outcome.value


def _scratch_of(executor, fmu: Path) -> Path:
    return _extract_in(executor, fmu).parent


def test_one_extraction_per_content_shared_by_workers_and_removed_at_close(fmu2, tmp_path):
    copy = tmp_path / "same-content.fmu"
    copy.write_bytes(fmu2.read_bytes())
    with PebbleExecutor(2) as pool:
        folders = {o.value for o in pool.run(extract_shared, enumerate([fmu2, copy, fmu2, copy]))}
        (folder,) = folders  # every worker found the one extraction (same SHA-256, two paths)
        assert (folder / "binaries").is_dir() and folder.parent.name.startswith("slopeland-run-")
        assert [p.name for p in folder.parent.iterdir() if p.is_dir()] == [folder.name]
    assert not folder.parent.exists()
