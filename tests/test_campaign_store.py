"""Campaign store: append-only records, half-written last line dropped, resume refuses another campaign."""

from __future__ import annotations

import json

import pytest

from slopeland.errors import ConfigError
from slopeland.verification.campaign.store import CampaignStore, read_records, scan_records
from slopeland.verification.engine import errored_record

MANIFEST = {"spec_identity": "abc", "fmu_sha256": "f", "map_sha256": None, "requirements_sha256": "r"}


def record(k: int, value: float = 1.0) -> dict:
    return {"index": k, "id": f"c-{k:05d}", "error": None, "metrics": {"x": value}, "events": {}, "verdicts": []}


def test_records_round_trip_bit_for_bit(tmp_path):
    store = CampaignStore(tmp_path)
    assert store.open(MANIFEST, resume=False) == {}
    values = [0.1, 1 / 3, 2.0**-1074, 1e308]
    for k, v in enumerate(values):
        store.append(record(k, v))
    store.close()
    assert [r["metrics"]["x"] for _, r in sorted(store.records().items())] == values


def test_half_written_last_line_is_dropped_and_cut_off_on_resume(tmp_path):
    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)
    store.append(record(0))
    store.append(record(1))
    store.close()
    with open(store.results_path, "ab") as f:
        f.write(json.dumps(record(2)).encode()[:25])  # killed mid-write
    assert sorted(read_records(store.results_path)) == [0, 1]
    resumed = CampaignStore(tmp_path)
    assert sorted(resumed.open(MANIFEST, resume=True)) == [0, 1]
    resumed.append(record(2))
    resumed.close()
    lines = store.results_path.read_text().splitlines()
    assert [json.loads(line)["index"] for line in lines] == [0, 1, 2]


def test_a_repeated_index_keeps_its_first_record(tmp_path):
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(record(4, 1.0)) + "\n" + json.dumps(record(4, 2.0)) + "\n")
    assert read_records(path)[4]["metrics"]["x"] == 1.0


def test_a_corrupt_complete_line_is_an_error(tmp_path):
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(record(0)) + "\nnot json\n")
    with pytest.raises(ConfigError, match="line 2: not a campaign record"):
        read_records(path)


def test_fresh_start_refuses_a_folder_with_results(tmp_path):
    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)
    store.append(record(0))
    store.close()
    with pytest.raises(ConfigError, match="--resume"):
        CampaignStore(tmp_path).open(MANIFEST, resume=False)


@pytest.mark.parametrize("key", ["spec_identity", "fmu_sha256", "requirements_sha256"])
def test_resume_refuses_another_campaign(tmp_path, key):
    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)
    store.close()
    with pytest.raises(ConfigError, match=f"cannot resume: {key} differs"):
        CampaignStore(tmp_path).open({**MANIFEST, key: "other"}, resume=True)


def test_resume_refuses_a_store_of_before_the_graded_duration_margins(tmp_path):
    """A manifest without margins_version holds records whose duration margins are seconds left."""
    from slopeland.verification.monitors.requirements import MARGINS_VERSION

    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)  # (MANIFEST has no margins_version: a store of before it)
    store.close()
    with pytest.raises(ConfigError, match=r"cannot resume: margins_version differs .*\(None on disk, 2 now\)"):
        CampaignStore(tmp_path).open({**MANIFEST, "margins_version": MARGINS_VERSION}, resume=True)


def test_resume_reports_duplicated_indices_keeps_one_and_rewrites_the_file(tmp_path):
    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)
    for k, v in [(0, 1.0), (1, 1.0), (0, 2.0), (2, 1.0), (1, 3.0)]:  # two concurrent writers' leftovers
        store.append(record(k, v))
    store.close()
    assert scan_records(store.results_path)[1] == [0, 1]
    resumed = CampaignStore(tmp_path)
    done = resumed.open(MANIFEST, resume=True)
    assert resumed.duplicates == [0, 1] and resumed.retried == []
    assert {k: r["metrics"]["x"] for k, r in done.items()} == {0: 1.0, 1: 1.0, 2: 1.0}  # the first of each
    resumed.close()
    lines = [json.loads(line) for line in store.results_path.read_text().splitlines()]
    assert [(r["index"], r["metrics"]["x"]) for r in lines] == [(0, 1.0), (1, 1.0), (2, 1.0)]


def test_scenarios_killed_from_outside_run_again_and_errors_only_when_asked(tmp_path):
    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)
    store.append(record(0))
    store.append(errored_record(1, "c-00001", "worker killed from outside (signal 9, SIGKILL: ...)", retry=True))
    store.append(errored_record(2, "c-00002", "worker crashed (signal 11, SIGSEGV)"))
    store.append(errored_record(3, "c-00003", "timed out: exceeded the time limit of 2 s (worker killed)"))
    store.close()
    resumed = CampaignStore(tmp_path)
    assert sorted(resumed.open(MANIFEST, resume=True)) == [0, 2, 3] and resumed.retried == [1]
    resumed.append(record(1, 5.0))  # the retry completed
    resumed.close()
    again = CampaignStore(tmp_path)
    assert sorted(again.open(MANIFEST, resume=True, retry_errors=True)) == [0, 1] and again.retried == [2, 3]
    again.close()
    assert sorted(read_records(store.results_path)) == [0, 1]  # the errored records left the file


def test_a_retried_record_gives_way_to_a_later_complete_one(tmp_path):
    path = tmp_path / "results.jsonl"
    lines = [errored_record(4, "c", "killed", retry=True), record(4, 7.0), record(4, 8.0), record(5, 1.0)]
    path.write_text("".join(json.dumps(r) + "\n" for r in lines))
    records, repeated = scan_records(path)
    assert records[4]["metrics"]["x"] == 7.0 and repeated == [4]


def test_a_corrupt_manifest_is_one_error(tmp_path):
    store = CampaignStore(tmp_path)
    store.open(MANIFEST, resume=False)
    store.close()
    (tmp_path / "campaign.json").write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigError, match=r"campaign.json: not UTF-8 text"):
        CampaignStore(tmp_path).open(MANIFEST, resume=True)
    (tmp_path / "campaign.json").write_text("{")
    with pytest.raises(ConfigError, match=r"campaign.json: not a campaign manifest"):
        CampaignStore(tmp_path).open(MANIFEST, resume=True)
