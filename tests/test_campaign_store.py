"""Campaign store: append-only records, half-written last line dropped, resume refuses another campaign."""

from __future__ import annotations

import json

import pytest

from slopeland.errors import ConfigError
from slopeland.verification.campaign.store import CampaignStore, read_records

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
