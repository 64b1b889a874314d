"""The falsification store: ``manifest.json`` and an append-only ``results.jsonl``.

The store is the campaign store (:class:`~slopeland.verification.campaign.store.CampaignStore`: each record
one line, flushed as written, a half-written last line cut off on resume) with its own manifest format
(:data:`MANIFEST_FORMAT`) and records keyed by ``(search, n)``: the search's name and the candidate's 1-based
position in the search's ask order. A resume refuses a folder whose manifest differs in any of
:data:`MUST_MATCH`; the budget is not among them (it may grow).
The command owns the folder (:func:`~slopeland.verification.outdir.owned_folder`) while the store is open.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..campaign.store import CampaignStore, Schema, check_campaign_record, check_fields
from ..validation import is_number

__all__ = ["MANIFEST_FORMAT", "MUST_MATCH", "FalsifyStore", "check_falsify_record", "record_key"]

MANIFEST_FORMAT = "slopeland-falsify/1"
MUST_MATCH = ("format", "spec_identity", "requirement_ids", "requirements_sha256", "combined", "optimizer",
              "seed", "noise_seed", "objective_version", "fmu_sha256", "map_sha256")  # fmt: skip


FIELDS: Schema = {
    "search": (lambda v: isinstance(v, str), "a string"), "target": (lambda v: isinstance(v, str), "a string"),
    "point": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "an integer >= 0"),
    "n": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an integer >= 1"),
    "generation": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "an integer >= 0"),
    "normalised": (lambda v: isinstance(v, list) and all(is_number(x) for x in v), "a list of numbers"),
    "values": (lambda v: isinstance(v, dict), "an object"), "objective": (is_number, "a number"),
    "falsified": (lambda v: isinstance(v, bool), "true or false"),
}  # fmt: skip
"""Fields a falsification record has beyond a campaign record's."""


def check_falsify_record(record: Any) -> None:
    """Raise ValueError unless ``record`` is a campaign record with every falsification field, each of its type."""
    check_campaign_record(record)
    check_fields(record, FIELDS)


def record_key(record: Mapping[str, Any]) -> tuple[str, int]:
    """A falsification record's key: (search name, position in the search's ask order)."""
    return record["search"], record["n"]


class FalsifyStore(CampaignStore):
    """``manifest.json`` and ``results.jsonl`` of one ``slopeland falsify`` output folder."""

    kind = "falsification"
    manifest_name = "manifest.json"
    manifest_format = MANIFEST_FORMAT
    must_match = MUST_MATCH
    key = staticmethod(record_key)
    check = staticmethod(check_falsify_record)
