"""What a campaign shows: pass rate with its confidence, metric percentiles, and the plots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from smrac_ros.campaign.metrics import metric_names
from smrac_ros.campaign.runner import ENVELOPE_EDGES
from smrac_ros.campaign.spec import CampaignSpec

PERCENTILES = (0, 1, 5, 25, 50, 75, 95, 99, 100)
CONFIDENCE = 0.95


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> List[float]:
    """The exact (Clopper-Pearson) two-sided interval of a binomial proportion k / n."""
    from scipy.stats import beta
    a = 1.0 - confidence
    low = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return [low, high]


def zero_failure_reliability(n: int, confidence: float = CONFIDENCE) -> float:
    """With no failure in n independent runs, the reliability shown at ``confidence``: (1 - c)^(1/n)."""
    return float((1.0 - confidence) ** (1.0 / n))


def percentiles(values) -> Dict[str, float]:
    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    out: Dict[str, float] = {"count": int(finite.size), "nan": int(v.size - finite.size)}
    if finite.size:
        for p, q in zip(PERCENTILES, np.percentile(finite, PERCENTILES)):
            out[{0: "min", 100: "max"}.get(p, f"p{p}")] = float(q)
        out["mean"] = float(finite.mean())
    return out


def _col(table, name) -> np.ndarray:
    return np.array(table.column(name).to_pylist(), dtype=float)


def summarize(spec: CampaignSpec, table, complete: bool, extra: Optional[dict] = None) -> dict:
    """summary.json of the finished members (``table``: the pyarrow Table of members.parquet)."""
    n = table.num_rows
    passed = int(sum(table.column("passed").to_pylist()))
    departed = int(_col(table, "departed").sum())
    out = {"campaign": spec.name, "base": spec.base_source, "runs": spec.runs, "completed": n, "complete": complete,
           "master_seed": spec.master_seed, "sampler": spec.sampler,
           "dispersions": [d.name for d in spec.dimensions], "criteria": [c.describe() for c in spec.criteria],
           "passed": passed, "failed": n - passed, "departed": departed,
           "pass_rate": passed / n if n else None,
           "pass_rate_ci95": clopper_pearson(passed, n) if n else None,
           "zero_failure_reliability": None}
    if n and passed == n:
        out["zero_failure_reliability"] = {
            "confidence": CONFIDENCE, "reliability_at_least": zero_failure_reliability(n),
            "statement": f"no failure in {n} runs: P(pass) >= {zero_failure_reliability(n):.5f} at "
                         f"{CONFIDENCE:.0%} confidence"}
    out["metrics"] = {name: percentiles(_col(table, name)) for name in metric_names(spec.base())}
    for prefix, name in (("tdm", "time_delay_margin"), ("tlm", "sensor_latency_margin")):
        if f"{prefix}_bounded_s" in table.column_names:
            out[name] = {
                kind: dict(percentiles(_col(table, f"{prefix}_{kind}_s")),
                           censored=int(sum(table.column(f"{prefix}_{kind}_censored").to_pylist())),
                           search_limit_s=spec.tdm_max_extra_steps * spec.base().dt_ns * 1e-9)
                for kind in ("bounded", "pass")}
    out.update(extra or {})
    return out


def most_influential(spec: CampaignSpec, table, k: int = 2) -> List[str]:
    """The ``k`` dispersed columns with the largest absolute Spearman rank correlation with ``rank_by``."""
    from scipy.stats import spearmanr
    target = _col(table, spec.rank_by)
    scores = []
    for name in table.column_names:
        if name == "member" or not any(name == d.name or name.startswith(d.key + "[") for d in spec.dimensions):
            continue
        try:
            x = _col(table, name)
        except (TypeError, ValueError):
            continue                               # a choice of strings: not ranked
        ok = np.isfinite(x) & np.isfinite(target)
        if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(target[ok]) == 0:      # a constant: no rank correlation
            continue
        rho = spearmanr(x[ok], target[ok]).statistic
        scores.append((abs(rho) if np.isfinite(rho) else 0.0, name))
    return [name for _, name in sorted(scores, reverse=True)[:k]]


def envelope_percentiles(counts: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """(len(qs), T, 3) percentile bands from envelope counts (the upper edge of the bin reached)."""
    cum = np.cumsum(counts, axis=-1)
    total = cum[..., -1:]
    out = np.full((len(qs),) + counts.shape[:2], np.nan)
    for j, q in enumerate(qs):
        reached = cum >= np.maximum(1, np.ceil(q / 100.0 * total))
        idx = np.argmax(reached, axis=-1)
        out[j] = np.where(total[..., 0] > 0, ENVELOPE_EDGES[idx + 1], np.nan)
    return out


def plots(spec: CampaignSpec, table, envelope: Optional[np.ndarray], dt_trace: float, outdir: Path) -> List[Path]:
    """Metric histograms, pass/fail over the two most influential dispersions, the envelope, the TDM histogram."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    passed = np.array(table.column("passed").to_pylist(), dtype=bool)
    from smrac_ros.systems import system_of
    system = system_of(spec.base())
    shown = list(system.summary_metrics or system.metric_keys)
    in_control = _col(table, "departed") == 0
    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    for ax, name in zip(axes.ravel(), shown):
        v = _col(table, name)[in_control]
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = np.percentile(v, [0.0, 99.9])
            beyond = int((v > hi).sum())
            if hi - lo <= 1e-9 * max(1.0, abs(lo)):      # (about) one value: 50 bins of a zero range do not exist
                lo, hi = lo - 0.5, lo + 0.5
            ax.hist(v, bins=50, range=(lo, hi), color="tab:blue", alpha=0.8)
            if beyond:
                ax.text(0.98, 0.95, f"{beyond} above {hi:.3g}", transform=ax.transAxes, ha="right", va="top", fontsize=8)
        for c in spec.criteria:
            if c.metric == name:
                for bound in (c.low, c.high):
                    if bound is not None:
                        ax.axvline(bound, color="tab:red", ls="--", lw=1)
        ax.set_title(name, fontsize=9)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{spec.name}: {int(in_control.sum())} of {table.num_rows} members in control (histograms); "
                 f"pass rate {passed.mean():.2%}")
    paths.append(save_png(fig, outdir / "metric_histograms.png"))

    top = most_influential(spec, table)
    if len(top) == 2:
        x, y = _col(table, top[0]), _col(table, top[1])
        fig, ax = plt.subplots(figsize=(7, 6))
        ax.scatter(x[passed], y[passed], s=6, c="tab:green", label=f"pass ({passed.sum()})", alpha=0.6)
        ax.scatter(x[~passed], y[~passed], s=14, c="tab:red", marker="x", label=f"fail ({(~passed).sum()})")
        ax.set_xlabel(top[0])
        ax.set_ylabel(top[1])
        ax.set_title(f"pass/fail over the two dispersions most rank-correlated with {spec.rank_by}", fontsize=9)
        ax.legend()
        ax.grid(True, alpha=0.3)
        paths.append(save_png(fig, outdir / "pass_fail.png"))

    if envelope is not None:
        fig = envelope_figure(system, envelope, dt_trace)
        fig.suptitle(f"{spec.name}: envelope of |error| over {table.num_rows} members "
                     f"(a member that departs leaves it then)")
        paths.append(save_png(fig, outdir / "attitude_envelope.png"))

    if "tdm_bounded_s" in table.column_names:
        fig, ax = plt.subplots(figsize=(8, 5))
        limit = spec.tdm_max_extra_steps * spec.base().dt_ns * 1e-9
        for kind, color in (("bounded", "tab:blue"), ("pass", "tab:orange")):
            v = _col(table, f"tdm_{kind}_s") * 1e3
            v = v[np.isfinite(v)]
            ax.hist(v, bins=np.arange(-0.5, spec.tdm_max_extra_steps + 1.5) * spec.base().dt_ns * 1e-6, alpha=0.6,
                    color=color, label=f"{kind} (median {np.median(v):.0f} ms)" if v.size else kind)
        ax.axvline(limit * 1e3, color="k", ls=":", lw=1, label="search limit (censored)")
        ax.set_xlabel("extra input delay the member tolerates [ms]")
        ax.set_ylabel("members")
        ax.set_title(f"{spec.name}: time-delay margin")
        ax.legend()
        ax.grid(True, alpha=0.3)
        paths.append(save_png(fig, outdir / "tdm_histogram.png"))
    return paths


def envelope_figure(system, envelope: np.ndarray, dt_trace: float):
    """The median, 90 %, 99 % and largest size of the error over time, one panel per axis the trace has.

    Parameters
    ----------
    system : System
        The campaign's system: a one-axis trace is its error; a trace with one axis per sigma label (one
        per attitude angle, say) takes those labels.
    envelope : ndarray (T, axes, bins)
        Counts (``runner.envelope_counts``).
    dt_trace : float
        The traces' sample period [s].
    """
    import matplotlib.pyplot as plt
    bands = envelope_percentiles(envelope, (50, 90, 99, 100))
    t = np.arange(envelope.shape[0]) * dt_trace
    n_axes = envelope.shape[1]
    labels = ((system.name,) if n_axes == 1 else tuple(system.sigma_labels) if n_axes == len(system.sigma_labels)
              else tuple(f"axis {a + 1}" for a in range(n_axes)))
    fig, axes = plt.subplots(n_axes, 1, figsize=(9, 4 if n_axes == 1 else 8), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for a, (ax, lab) in enumerate(zip(axes, labels)):
        ax.fill_between(t, 0, bands[2, :, a], color="tab:blue", alpha=0.15, label="99 %")
        ax.fill_between(t, 0, bands[1, :, a], color="tab:blue", alpha=0.3, label="90 %")
        ax.plot(t, bands[0, :, a], color="tab:blue", label="median")
        ax.plot(t, bands[3, :, a], color="k", lw=0.7, ls=":", label="max")
        ax.set_ylabel(f"|{lab} error| [{system.error_unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    axes[-1].set_xlabel("time [s]")
    return fig


def save_png(fig, path: Path, dpi: int = 90) -> Path:
    """Lay ``fig`` out, write it to ``path`` at ``dpi`` and close it; returns ``path``."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def resilience_plot(key: str, points: List[dict], rank_by: str, path: Path) -> Path:
    """Pass rate (with its interval) and the rank metric's percentiles against one uncertainty's size."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    for variant, color in (("adaptive", "tab:blue"), ("no_adaptation", "tab:red")):
        pts = [p for p in points if p["variant"] == variant]
        if not pts:
            continue
        v = np.array([p["value"] for p in pts])
        rate = np.array([p["pass_rate"] for p in pts])
        ci = np.array([p["pass_rate_ci95"] for p in pts])
        a1.plot(v, 100 * rate, "o-", color=color, label=variant)
        a1.fill_between(v, 100 * ci[:, 0], 100 * ci[:, 1], color=color, alpha=0.2)
        med = np.array([p["metrics"][rank_by].get("p50", np.nan) for p in pts])
        p95 = np.array([p["metrics"][rank_by].get("p95", np.nan) for p in pts])
        a2.plot(v, med, "o-", color=color, label=f"{variant} median")
        a2.plot(v, p95, "s--", color=color, label=f"{variant} 95th percentile")
    a1.set_ylabel("pass rate [%] (95 % CI)")
    a1.legend()
    a1.grid(True, alpha=0.3)
    a2.set_ylabel(rank_by)
    a2.set_xlabel(key)
    a2.legend(fontsize=8)
    a2.grid(True, alpha=0.3)
    fig.suptitle(f"resilience to {key}")
    return save_png(fig, Path(path))


def finite_or_none(obj):
    """A JSON-safe copy (NaN and infinities become null)."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return finite_or_none(obj.item())
    return obj
