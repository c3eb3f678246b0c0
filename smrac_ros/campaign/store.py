"""A campaign's output directory: append-only chunk files, so nothing that finished is ever lost.

Layout::

    DIR/campaign.json              the campaign as run (its payload); --resume must match it
    DIR/campaign.yaml              the file it came from
    DIR/chunks/members/NNNNNNN-K.parquet   K members from index NNNNNNN (one per finished task)
    DIR/chunks/members/NNNNNNN-K.envelope.npy   that chunk's attitude-error histograms
    DIR/chunks/tdm/...             time-delay margins (--time-delay-margin), the same way
    DIR/members.parquet            every finished member, sorted by index (written at the end,
                                   and on Ctrl-C)

Each chunk is written to a temporary name and renamed, so a chunk file is whole or absent. The
client writes them as results arrive; workers need no shared file system.
"""

from __future__ import annotations

import json
import sys
import os
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Set

import numpy as np

from smrac_ros.campaign.spec import CampaignError, CampaignSpec
from smrac_ros.scenario import all_fields

# tlm: the sensor-latency margins; gm: the gain margins; fm: the frozen loop's frequency-domain margins
KINDS = ("members", "tdm", "tlm", "gm", "fm")
# a campaign key a stored campaign may not have (written before it existed), at the value that changes nothing
CAMPAIGN_DEFAULTS = {"frozen_members": 24, "frozen_instants_s": [], "tdm_resolution_s": 0.0}
# a campaign key that changes only one margin's grid: --resume with another value flies that margin again
# (its chunks dropped) and keeps the members and every other margin
MARGIN_GRID_KEYS = {"tdm_resolution_s": "tdm"}


def campaign_differences(stored: dict, payload: dict) -> List[str]:
    """What makes two campaign payloads fly different members (empty: the same campaign).

    The base scenario is compared as its members see it, base values with the overrides applied,
    so a key moved between a campaign file's base and its overrides changes nothing. A key the
    stored campaign does not have (it was written before the key existed) counts at what flew before
    it (``Field.before``, else its schema default: a new key's default reproduces the records of before,
    bit for bit, unless it says otherwise). A key that only
    another law reads (``class_laws.LAW_OWN_KEYS``: a tuning of the adaptive INDIs, say) changes nothing
    for a campaign of one law, the same in both.
    """
    from smrac_ros.systems.class_laws import LAW_OWN_KEYS
    diff = sorted(k for k in set(stored) | set(payload)
                  if k not in ("base_values", "overrides")
                  and stored.get(k, CAMPAIGN_DEFAULTS.get(k)) != payload.get(k, CAMPAIGN_DEFAULTS.get(k)))
    defaults = json.loads(json.dumps({f.key: f.default if f.before is None else f.before
                                      for _, fields in all_fields() for f in fields}))

    def members_see(p: dict) -> dict:
        return {**defaults, **p.get("base_values", {}), **p.get("overrides", {})}

    a, b = members_see(stored), members_see(payload)
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    law = b.get("controller.law")
    if a.get("controller.law") == law and not any(d["key"] == "controller.law" for p in (stored, payload)
                                                   for d in p.get("dimensions", ())):
        unread = {k for other, own in LAW_OWN_KEYS.items() if other != law for k in own}
        keys = [k for k in keys if k not in unread]
    if keys:
        diff.append(f"the base scenario: {', '.join(keys)}")
    return diff


class CampaignStore:
    """The output directory of one campaign.

    Parameters
    ----------
    root : path
    spec : CampaignSpec
    resume : bool
        False: ``root`` must not exist or be empty. True: ``root`` must hold the same campaign
        (``campaign.json`` equal to ``spec.payload()``); a missing root starts afresh.
    """

    def __init__(self, root, spec: CampaignSpec, resume: bool) -> None:
        self.root = Path(root)
        self.spec = spec
        payload = json.loads(json.dumps(spec.payload()))
        marker = self.root / "campaign.json"
        if self.root.exists() and not self.root.is_dir():
            raise CampaignError(f"--output {self.root}: exists and is not a directory")
        if self.root.is_dir() and any(self.root.iterdir()):
            if not resume:
                raise CampaignError(f"--output {self.root}: exists and is not empty; pass --resume to continue "
                                    f"the campaign in it, or choose another directory")
            if not marker.is_file():
                raise CampaignError(f"--resume: {self.root} holds no campaign (no campaign.json)")
            stored = json.loads(marker.read_text())
            diff = campaign_differences(stored, payload)
            if diff and set(diff) <= set(MARGIN_GRID_KEYS):
                for key in diff:
                    for f in (self.root / "chunks" / MARGIN_GRID_KEYS[key]).glob("*.parquet"):
                        f.unlink()
                    print(f"campaign: --resume with {key} {payload.get(key)} (was {stored.get(key, CAMPAIGN_DEFAULTS[key])}): "
                          f"the {MARGIN_GRID_KEYS[key]} margin is flown again, the rest kept", file=sys.stderr)
                marker.write_text(json.dumps(payload, indent=1))
                (self.root / "campaign.yaml").write_text(spec.source_text)
                diff = []
            if diff:
                raise CampaignError(f"--resume: {self.root} holds a different campaign (differs in: "
                                    f"{', '.join(diff)}); resume with the same file and --runs")
        else:
            if not self.root.parent.is_dir():
                raise CampaignError(f"--output {self.root}: parent {self.root.parent} does not exist")
            self.root.mkdir(exist_ok=True)
            marker.write_text(json.dumps(payload, indent=1))
            (self.root / "campaign.yaml").write_text(spec.source_text)
        for kind in KINDS:
            (self.root / "chunks" / kind).mkdir(parents=True, exist_ok=True)

    # -- chunks ------------------------------------------------------------------------------
    def _chunk_files(self, kind: str) -> List[Path]:
        return sorted((self.root / "chunks" / kind).glob("*.parquet"))

    def done(self, kind: str = "members") -> Set[int]:
        """Member indices with a finished chunk."""
        import pyarrow.parquet as pq
        out: Set[int] = set()
        for f in self._chunk_files(kind):
            out.update(pq.read_table(f, columns=["member"]).column("member").to_pylist())
        return out

    def missing(self, indices: Iterable[int], kind: str = "members") -> List[int]:
        done = self.done(kind)
        return [i for i in indices if i not in done]

    def write_chunk(self, kind: str, columns: Dict[str, list], envelope: Optional[np.ndarray] = None) -> Path:
        """Write one finished chunk (atomically: a temporary name, then a rename)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        members = columns["member"]
        stem = f"{min(members):07d}-{len(members)}"
        folder = self.root / "chunks" / kind
        if envelope is not None:                    # first: a chunk's parquet file means it is complete
            tmp = folder / f".{stem}.envelope.npy.tmp"
            with open(tmp, "wb") as fh:
                np.save(fh, envelope)
            os.replace(tmp, folder / f"{stem}.envelope.npy")
        tmp = folder / f".{stem}.parquet.tmp"
        pq.write_table(pa.table(columns), tmp)
        final = folder / f"{stem}.parquet"
        os.replace(tmp, final)
        return final

    def table(self, kind: str = "members"):
        """Every finished member of ``kind`` as one pyarrow Table sorted by index (None if none)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        files = self._chunk_files(kind)
        if not files:
            return None
        t = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
        return t.sort_by("member")

    def envelope(self) -> Optional[np.ndarray]:
        """The summed envelope counts of every finished member chunk."""
        total = None
        for f in self._chunk_files("members"):
            e = f.with_name(f.name.replace(".parquet", ".envelope.npy"))
            if e.is_file():
                c = np.load(e)
                total = c if total is None else total + c
        return total

    def consolidate(self):
        """``members.parquet``: the finished members (joined with their margins, if any), by index."""
        import pyarrow.parquet as pq
        t = self.table("members")
        if t is None:
            return None
        for kind in KINDS[1:]:
            margins = self.table(kind)
            if margins is not None:
                t = t.join(margins, "member", join_type="left outer").sort_by("member")
        tmp = self.root / ".members.parquet.tmp"
        pq.write_table(t, tmp)
        os.replace(tmp, self.root / "members.parquet")
        return t
