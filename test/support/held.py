"""Digests of today's results, so a change of the house can be held to leave every number as it was.

``python test/support/held.py --write`` records them (``test/held/results.json``) on the code whose
numbers are the reference; ``test/test_held_results.py`` recomputes each and compares. A digest is
SHA-256 over the exact bytes of a record's arrays (float64, with their shapes) and its ``meta``, so it
holds a result bit for bit. Each entry also keeps a few plain numbers, so a failure says how far a
result moved, not only that it did.

The bits depend on the CPU as well as on the code: numpy's vectorised sums and products take another
order of additions under AVX-512 than under AVX2 (results differ by about 1e-15). So the digests are
held per platform (:func:`platform`, e.g. ``x86_64/X86_V4``), each set recorded from the same commit.
On a platform with no set of its own, a result is held to the plain numbers of another set, to a
relative 1e-9, and the check says it could not compare bits there.

What is held:
- every shipped scenario through ``run_sampled`` (the aircraft on the structured plant and on JSBSim,
  the spacecraft on our hub and on Basilisk);
- ``run_all --in-process`` of the paper's disturbed case and of the spacecraft, read back from the
  recording;
- a 200-member batched campaign of the paper's disturbed case (its members' metrics);
- a ``--compare`` result (SMRAC and the incremental SMRAC on the same 8 members, with the fault cases,
  both margins and a sweep).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import fields, is_dataclass
from pathlib import Path

import numpy as np

if __name__ == "__main__":         # run as a script: the package from this checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

REPO = Path(__file__).resolve().parents[2]
HELD = REPO / "test" / "held" / "results.json"

# every shipped scenario (the campaign files, presets and worker settings are not scenarios)
NOT_SCENARIOS = ("campaign_", "compare_", "dask_worker", "sensors_")
SCENARIOS = tuple(sorted(p.name for p in (REPO / "config").glob("*.yaml") if not p.name.startswith(NOT_SCENARIOS)))
IN_PROCESS = ("paper_disturbed.yaml", "spacecraft_disturbed.yaml")
CAMPAIGN = "campaign:200"
COMPARE = "compare:8"
COMPARED = ("smrac", "incremental_smrac")      # the paper's law and the practitioners' (the others: the same machinery)


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in sorted(v.items())}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        return repr(float(v))
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def digest_arrays(arrays: dict, meta: dict = None) -> str:
    """SHA-256 over named arrays (float64 bytes and shapes, in name order) and ``meta``."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(np.asarray(arrays[name], dtype=float))
        h.update(f"{name}{a.shape}".encode())
        h.update(a.tobytes())
    h.update(json.dumps(_jsonable(meta or {}), sort_keys=True).encode())
    return h.hexdigest()


def record_arrays(rec) -> dict:
    """A record's arrays by name (any record type: every array field of the dataclass)."""
    assert is_dataclass(rec)
    return {f.name: getattr(rec, f.name) for f in fields(rec) if isinstance(getattr(rec, f.name), np.ndarray)}


# what a result is: these arrays, and these entries of its meta (the rest of meta describes the run)
CANONICAL = ("t", "x", "ref", "u", "applied", "A_hat", "B_hat", "measured", "diagnostics")
META = ("status", "departure_time", "failure", "failure_time")


def canonical(rec) -> dict:
    """A record's numbers under one set of names, whatever its type calls them: x is the truth's whole
    state (sigma, omega and eta), applied what the actuators gave (the aircraft's record named it surfaces)."""
    a = record_arrays(rec)
    out = {k: a[k] for k in CANONICAL if k in a and a[k].size}
    if "surfaces" in a and "applied" not in a:
        out["applied"] = a["surfaces"]
    if "eta" in a and a["eta"].size:
        out["x"] = np.concatenate([a["x"], a["eta"]], axis=1)
    return out


def record_entry(rec, names=None, meta_keys=META) -> dict:
    """The held entry of a record: its digest over ``names`` of its canonical arrays (all of them by
    default) and meta's ``meta_keys`` entries, with a few plain numbers."""
    arrays = canonical(rec)
    names = sorted(arrays) if names is None else names
    missing = [k for k in names if k not in arrays]
    if missing:
        raise AssertionError(f"the record has no {missing} any more (it has {sorted(arrays)})")
    meta = {k: rec.meta[k] for k in meta_keys if k in rec.meta}
    x = arrays["x"]
    return {"digest": digest_arrays({k: arrays[k] for k in names}, meta), "fields": names, "steps": int(len(x)),
            "status": rec.meta.get("status"), "x_last": [float(v) for v in x[-1]],
            "u_abs_sum": float(np.abs(arrays["u"]).sum())}


def sampled(name: str, names=None, meta_keys=META) -> dict:
    from smrac_ros.scenario import Scenario
    from smrac_ros.systems import run_sampled
    return record_entry(run_sampled(Scenario.from_yaml(REPO / "config" / name)), names, meta_keys)


def in_process(name: str, names=None, meta_keys=META) -> dict:
    """``run_all --in-process`` of a shipped scenario, read back from its recording."""
    from smrac_ros.tools import mcap_run
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        subprocess.run([sys.executable, "-m", "smrac_ros.tools.run_all", "--config", str(REPO / "config" / name),
                        "--in-process", "--no-report", "--output", str(out)], check=True, cwd=REPO, env=env,
                       capture_output=True, timeout=1800)
        mcap = out / "run.mcap"
        return record_entry(mcap_run.record_from_mcap(mcap), names, meta_keys)


def _campaign(tmp: Path, text: str, *args) -> Path:
    spec = tmp / "c.yaml"
    spec.write_text(text)
    out = tmp / "out"
    subprocess.run([sys.executable, "-m", "smrac_ros.tools.campaign", "--no-progress", "--config", str(spec), "--workers", "0",
                    "--output", str(out), *args], check=True, cwd=REPO, capture_output=True, timeout=3600)
    return out


CAMPAIGN_TEXT = """\
campaign:
  name: held
  base: paper_disturbed.yaml
  overrides: {scenario.duration: 20.0}
  runs: 200
  master_seed: 11
dispersions:
  perturbation.seed: {dist: seed}
  initial_errors.attitude_deg: {dist: uniform, low: -5.0, high: 5.0}
  disturbance.accel_dps2: {dist: direction}
  actuators.delay_steps: {dist: choice, values: [0, 1]}
criteria:
  - {metric: departed, max: 0}
"""

# metric columns only: the tables also hold each chunk's wall time
TIMING = ("wall_s", "elapsed_s", "members_per_s", "peak_rss")


def table_entry(path: Path) -> dict:
    import pyarrow.parquet as pq
    t = pq.read_table(path).to_pydict()
    cols = {k: v for k, v in t.items() if not any(w in k for w in TIMING)}
    arrays, text = {}, {}
    for k, v in cols.items():
        try:
            arrays[k] = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            text[k] = [str(x) for x in v]
    rows = np.array([arrays[k] for k in sorted(arrays)]).T
    return {"digest": digest_arrays(arrays, text), "rows": len(next(iter(cols.values()))), "columns": sorted(cols),
            "member_sums": [float(v) for v in np.nansum(rows, axis=1)],
            "member_peaks": [float(v) for v in arrays.get("all.attitude.peak", np.zeros(len(rows)))]}


def campaign() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = _campaign(Path(tmp), CAMPAIGN_TEXT)
        return table_entry(out / "members.parquet")


def compare() -> dict:
    """``--compare`` of ``COMPARED`` on the same 8 members, with the fault rows, margins and a sweep:
    comparison.json without its wall times."""
    with tempfile.TemporaryDirectory() as tmp:
        # the frozen loop came after the hold (test_frozen_loop holds it): not flown here
        out = _campaign(Path(tmp), CAMPAIGN_TEXT.replace("runs: 200", "runs: 8\n  frozen_members: 0"), "--compare", ",".join(COMPARED),
                        "--resilience", "perturbation.fraction=0.3,0.6")
        result = json.loads((out / "comparison.json").read_text())
        result = _untimed(result)
        for row in result["laws"].values():        # the gain margins came after the hold: test_compare holds them
            row.pop("gain_margin_db", None)
            row.pop("gain_requirement", None)
        return {"digest": digest_arrays({}, result), "laws": list(COMPARED),
                "numbers": _numbers({k: v for k, v in result.items() if k != "faults"}),
                "fault_numbers": _numbers(result.get("faults", {}))}


def _numbers(v) -> list:
    """Every number of a comparison's result, in key order (NaN kept)."""
    if isinstance(v, dict):
        return [x for k in sorted(v) for x in _numbers(v[k])]
    if isinstance(v, list):
        return [x for e in v for x in _numbers(e)]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return [float(v)]
    if v is None:
        return [float("nan")]
    return []


def _untimed(v):
    """A comparison's result without its wall times."""
    if isinstance(v, dict):
        return {k: _untimed(x) for k, x in v.items() if not any(w in k for w in TIMING)}
    if isinstance(v, list):
        return [_untimed(x) for x in v]
    return v


def compute(name: str, names=None, meta_keys=META) -> dict:
    """The entry of one held result by its name (a config's file name, ``in_process:<config>``, ...);
    ``names``: a record's arrays to digest (a held entry's ``fields``; default all); ``meta_keys``: its
    meta's entries to digest."""
    if name == CAMPAIGN:
        return campaign()
    if name == COMPARE:
        return compare()
    if name.startswith("in_process:"):
        return in_process(name.split(":", 1)[1], names, meta_keys)
    return sampled(name, names, meta_keys)


def platform() -> str:
    """What the bits of a result depend on besides the code: the machine and numpy's SIMD level."""
    import platform as host
    from numpy._core._multiarray_umath import __cpu_features__ as features
    levels = [k for k in ("X86_V2", "X86_V3", "X86_V4") if features.get(k)]
    return f"{host.machine()}/{levels[-1] if levels else 'baseline'}"


def load(tag: str = None) -> dict:
    """The held entries by name of platform ``tag`` (default: this one's; {} when it has none)."""
    return json.loads(HELD.read_text())["platforms"].get(tag or platform(), {})


PLAIN_RTOL = 1e-9       # on a platform without digests of its own: the plain numbers to this

# The results before the law was written once over a leading member axis (the one stack's, held bit for
# bit until then): the law's sums now run in another order, so they moved by rounding. Every result
# stays within PLAIN_RTOL of them, on every platform, but for the members flying at the edge of control,
# where round-off grows exponentially: a campaign member whose attitude error passed EDGE_DEG (member 135
# of the held campaign: 1e-16 apart at 10 s, 4e-4 at 15 s, and it departs in one run and not in the
# other), and the fault cases of a comparison (members at the departure limit after the fault, and the
# incremental SMRAC's after the damage: 1e-16 apart at the fault, 1e-5 9 s later), held to FAULT_RTOL.
BEFORE_ONE_LAW = "before_one_law"
EDGE_DEG = 30.0
FAULT_RTOL = 2e-2


def _plain_moved(want: dict, got: dict) -> dict:
    """(held, now) of each plain number of an entry that moved: floats beyond ``PLAIN_RTOL``, the rest at all."""
    moved = {}
    if "member_sums" in want:       # a campaign's members, those inside EDGE_DEG
        inside = [i for i, p in enumerate(want["member_peaks"]) if p < EDGE_DEG]
        want = dict(want, member_sums=[want["member_sums"][i] for i in inside])
        got = dict(got, member_sums=[got["member_sums"][i] for i in inside] if len(got.get("member_sums", ())) ==
                   len(want["member_peaks"]) else got.get("member_sums"))
    if "fault_numbers" in want:
        w, g = want["fault_numbers"], got.get("fault_numbers")
        if np.shape(w) != np.shape(g) or not np.allclose(w, g, rtol=FAULT_RTOL, atol=0.0, equal_nan=True):
            moved["fault_numbers"] = "beyond FAULT_RTOL"
    for k in ("steps", "status", "rows", "columns", "laws", "x_last", "u_abs_sum", "member_sums", "numbers"):
        if k not in want:
            continue
        w, g = want[k], got.get(k)
        numeric = isinstance(w, float) or (isinstance(w, list) and bool(w) and all(isinstance(v, float) for v in w))
        if numeric:
            same = np.shape(w) == np.shape(g) and bool(np.allclose(w, g, rtol=PLAIN_RTOL, atol=0.0, equal_nan=True))
        else:
            same = w == g
        if not same:
            moved[k] = (w, g)
    return moved


def check(name: str) -> None:
    """Fail (AssertionError) unless ``name``'s result now is the held one, saying what moved."""
    data = json.loads(HELD.read_text())
    sets = data["platforms"]
    own = sets.get(platform())
    want = (own or next(iter(sets.values())))[name]
    # an entry held without a status was a record whose meta said nothing (the aircraft's recording read
    # back before every record had the loop's meta): its digest has no meta
    got = compute(name, want.get("fields"), META if want.get("status") is not None or "fields" not in want else ())
    before = data.get(BEFORE_ONE_LAW, {}).get(name)
    if before is not None:
        moved = _plain_moved(before, got)
        if moved:
            raise AssertionError(f"{name}: the result moved beyond {PLAIN_RTOL} from the one the law gave before it "
                                 f"was written over the member axis; (then, now): {moved}")
    if own is None:
        moved = _plain_moved(want, got)
        if moved:
            raise AssertionError(f"{name}: the result is not the held one (platform {platform()} has no digests; "
                                 f"held to the plain numbers to {PLAIN_RTOL}); (held, now): {moved}")
        return
    if got["digest"] != want["digest"]:
        moved = {k: (want.get(k), got.get(k)) for k in got if k != "digest" and want.get(k) != got.get(k)}
        raise AssertionError(f"{name}: the result is not the held one; (held, now) of what moved: "
                             f"{moved or 'no plain number, only the bits'}")


NAMES = SCENARIOS + tuple(f"in_process:{n}" for n in IN_PROCESS) + (CAMPAIGN, COMPARE)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"record them in {HELD.relative_to(REPO)}, as this "
                    f"platform's ({platform()})")
    ap.add_argument("names", nargs="*", default=list(NAMES))
    args = ap.parse_args(argv)
    sets = json.loads(HELD.read_text())["platforms"] if HELD.exists() else {}
    held = sets.setdefault(platform(), {})
    import time
    for name in args.names:
        t0 = time.perf_counter()
        entry = compute(name)
        print(f"{name}: {entry['digest'][:16]} ({time.perf_counter() - t0:.1f} s)", flush=True)
        held[name] = entry
    if args.write:
        HELD.parent.mkdir(parents=True, exist_ok=True)
        data = json.loads(HELD.read_text()) if HELD.exists() else {}
        data["platforms"] = sets
        HELD.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
