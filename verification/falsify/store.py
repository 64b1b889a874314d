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

from slopeland.verification.campaign.store import CampaignStore

__all__ = ["MANIFEST_FORMAT", "MUST_MATCH", "FalsifyStore", "record_key"]

MANIFEST_FORMAT = "slopeland-falsify/1"
MUST_MATCH = ("format", "spec_identity", "requirement_ids", "requirements_sha256", "combined", "optimizer",
              "seed", "noise_seed", "objective_version", "fmu_sha256", "map_sha256")  # fmt: skip


def record_key(record: Mapping[str, Any]) -> tuple[str, int]:
    """A falsification record's key: (search name, position in the search's ask order)."""
    return str(record["search"]), int(record["n"])


class FalsifyStore(CampaignStore):
    """``manifest.json`` and ``results.jsonl`` of one ``slopeland falsify`` output folder."""

    kind = "falsification"
    manifest_name = "manifest.json"
    manifest_format = MANIFEST_FORMAT
    must_match = MUST_MATCH
    key = staticmethod(record_key)
