"""Stable scenario keys: a scenario's key comes from its id alone, so it is the same in every run and selection of
its file, adding a scenario moves no other key, and a campaign's scenarios are keyed by their draw index.

The oracle is the documented rule computed here independently (:func:`_key`), not the code's own output."""

from __future__ import annotations

import hashlib
import itertools
import json

import numpy as np

from slopeland.verification.cosim.scenario import load_scenario_set
from slopeland.verification.engine.plan import default_scenarios_path
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.reports.model import build_view, scenario_keys

ALPHABET = "0123456789ABCDEFGHJKMNPQRSTVWXYZ"


def _key(scenario_id: str, chars: int = 3) -> str:
    """S and the first ``chars`` base-32 digits (Crockford's alphabet, least significant first) of the id's
    SHA-256 read as one big-endian number."""
    number = int(hashlib.sha256(scenario_id.encode()).hexdigest(), 16)
    return "S" + "".join(ALPHABET[(number >> (5 * i)) & 31] for i in range(chars))


def _default_ids() -> list[str]:
    return [s.id for s in load_scenario_set(default_scenarios_path())]


def test_a_key_is_the_same_in_the_whole_default_set_in_any_selection_and_after_an_insertion():
    ids = _default_ids()
    whole = scenario_keys(ids)
    assert whole == {sid: _key(sid) for sid in ids} and len(set(whole.values())) == len(ids)
    rng = np.random.default_rng(8)
    selections = [[sid] for sid in ids] + [list(rng.choice(ids, size=len(ids) // 2, replace=False)) for _ in range(20)]
    for selection in [*selections, ids[::-1]]:
        assert scenario_keys(selection) == {sid: whole[sid] for sid in selection}
    inserted = scenario_keys([*ids[:5], "a-new-scenario", *ids[5:]])
    assert {sid: inserted[sid] for sid in ids} == whole


def test_ids_sharing_a_key_both_get_one_character_more_and_the_others_keep_theirs():
    seen: dict[str, str] = {}
    for n in itertools.count():  # the birthday bound: a shared three-character key within a few hundred ids
        sid = f"case-{n}"
        if _key(sid) in seen:
            first, second = seen[_key(sid)], sid
            break
        seen[_key(sid)] = sid
    keys = scenario_keys(["paper-flat-sp0.1-indi", first, second])
    assert keys == {"paper-flat-sp0.1-indi": _key("paper-flat-sp0.1-indi"), first: _key(first, 4),
                    second: _key(second, 4)}  # fmt: skip
    assert keys[first] != keys[second]  # (true of these two: the fourth digits differ)


def test_a_campaigns_scenarios_are_keyed_by_their_draw_index():
    results = RunResults([ScenarioResult(f"dispersed-{k:05d}", {}, None, [], None) for k in (43, 7, 1000)],
                         kind="campaign")  # fmt: skip
    assert build_view(results, []).keys == {"dispersed-00043": "#43", "dispersed-00007": "#7",
                                            "dispersed-01000": "#1000"}  # fmt: skip


def test_verify_of_a_selection_reports_the_keys_of_the_whole_set(slopeland, tmp_path):
    """``verify -k`` of two default scenarios: results.json gives each the key it has in the whole default set."""
    done = slopeland("verify", "-k", "slope20 and indi", "--out", tmp_path / "out", "--no-plots", "--no-rrd",
                     "--jobs", "1")  # fmt: skip
    assert done.returncode in (0, 1), done.stderr
    scenarios = json.loads((tmp_path / "out" / "results.json").read_text())["scenarios"]
    assert len(scenarios) >= 1 and all(s["key"] == _key(s["id"]) for s in scenarios)
    whole = scenario_keys(_default_ids())
    assert all(s["key"] == whole[s["id"]] for s in scenarios)
