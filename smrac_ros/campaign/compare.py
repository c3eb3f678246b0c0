"""The comparison of laws on one campaign (``campaign --compare``): its cases, its table, its figures.

Every law flies the same members: the same draws (the member's scenario depends on the master
seed and its index alone, never on ``controller.law``), so the same plants, initial errors,
disturbances and, with ``sensors.seed`` dispersed, the same noise (common random numbers). The
driver (``smrac_ros.tools.campaign``) runs one sub-campaign per law and case into ``DIR/<law>/``;
this module turns their tables into ``comparison.json``, ``comparison.md`` and ``plots/``. No Dask.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from smrac_ros.campaign.runner import GAIN_STEP_DB, GAIN_TOP, gain_searches
from smrac_ros.campaign.summary import _col, finite_or_none, percentiles, save_png     # _col: a None is NaN

FAULT_TIME_S = 6.0          # the fault cases' faults.time_s (the system's own cases: System.fault_cases)


def parse_laws(text: str, base) -> List[str]:
    """``"smrac,indi"`` -> the laws, each known and named once (``ValueError`` naming the bad one).
    ``base``: the campaign's base scenario, whose system says which laws are known (``System.laws`` and
    the class's)."""
    from smrac_ros.systems import system_of
    from smrac_ros.systems.class_laws import law_choices
    laws = [w.strip() for w in text.split(",") if w.strip()]
    known = tuple(law_choices(system_of(base)))
    for law in laws:
        if law not in known:
            raise ValueError(f"--compare: unknown law {law!r} (known: {', '.join(known)})")
    if not laws or len(set(laws)) != len(laws):
        raise ValueError(f"--compare: a comma-separated list of distinct laws, got {text!r}")
    return laws


def law_row(table, base=None, frozen_at=()) -> dict:
    """The comparison's numbers of one law from its members table (``base``: the campaign's base
    scenario): the percentiles of its system's ``compare_columns`` (each metric by default), the share
    of members whose B_hat ends nearer the truth, and the margins that were flown (``frozen_at``: the
    instants the frozen loop was linearised at, :meth:`CampaignSpec.frozen_at`)."""
    from smrac_ros.systems import system_of
    system = system_of(base)
    n = table.num_rows
    in_control = int(n - _col(table, "departed").sum())
    row = {"members": n, "in_control": in_control, "passed": int(sum(table.column("passed").to_pylist()))}
    for key, name in system.compare_columns or tuple((k, k) for k in system.metric_keys):
        row[key] = percentiles(_col(table, name))
    if "B_hat_error_initial" in table.column_names:
        b0, b1 = _col(table, "B_hat_error_initial"), _col(table, "B_hat_error_final")
        row["B_hat_error_smaller_at_end"] = float(np.mean(b1 < b0)) if n else math.nan
    for prefix, name in (("tdm", "input_delay_margin"), ("tlm", "sensor_latency_margin")):
        if f"{prefix}_bounded_s" in table.column_names:
            row[name] = percentiles(_col(table, f"{prefix}_bounded_s"))
    alone = [f"gm_{d}_{c}_bounded_db" for d, c in gain_searches(system.input_labels) if c != "all"]
    gains = {f"{d}_{c}": percentiles(_col(table, f"gm_{d}_{c}_bounded_db"))
             for d, c in gain_searches(system.input_labels) if f"gm_{d}_{c}_bounded_db" in table.column_names}
    if gains:
        row["gain_margin_db"] = gains
        # loop at a time, up and down on every channel (NaN: not in control at all, a failure)
        met = np.all(np.stack([_col(table, name) for name in alone]) >= GAIN_REQUIREMENT_DB, axis=0)
        failing = int(n - met.sum())
        row["gain_requirement"] = {"db": GAIN_REQUIREMENT_DB, "members": n, "failing": failing,
                                   "confidence": met_with_confidence(n, failing, REQUIREMENT_FRACTION)}
    frozen = frozen_row(table, system.input_labels, frozen_at)
    if frozen:
        row["frozen_margins"] = frozen
    return row


PHASE_REQUIREMENT_DEG = 45.0       # MIL-F-9490D's phase margin at the actuator input, one loop at a time
AGREEMENT_DB = 1.0                 # a frozen loop's gain margin agrees with the time-domain one within this
# a realisation whose response misses the measured one by more than this fraction of its peak does not stand
# for the loop: its member's margins are counted and named in the table, to be read with that in mind
FIT_LIMIT = 0.1


def _margin_percentiles(values: np.ndarray) -> dict:
    """Least, 1st percentile and median of margins (NaN: none; inf, no crossing, is kept), without arithmetic
    on inf."""
    v = values[~np.isnan(values)]
    if not v.size:
        return {"count": 0}
    return {"count": int(v.size), "min": float(v.min()), "p1": float(np.percentile(v, 1, method="lower")),
            "p50": float(np.percentile(v, 50, method="lower"))}


def frozen_row(table, labels, instants_s=()) -> Optional[dict]:
    """The frozen loop's margins of one law (``fm_*`` columns, :func:`campaign.runner.frequency_margins`): each
    channel's classical margins and disk margin, the multiloop disk margin, the 6 dB / 45 deg requirement
    judged on the members linearised, and the agreement with the time-domain gain margins on the same
    members (where both exist and the time-domain one is inside its grid). ``members`` counts every member the
    frozen loop was flown on: one with no instant linearised (out of control, or its actuators saturated, the
    loop open) has no margin and misses the requirement. None when none was flown."""
    if "fm_frozen" not in table.column_names:
        return None
    flown = np.array([v is not None for v in table.column("fm_frozen").to_pylist()])
    n = int(flown.sum())
    if not n:
        return None
    col = {name: _col(table, f"fm_{name}")[flown] for name in
           [f"{k}_{c}_{u}" for c in labels for k, u in (("gm_up", "db"), ("gm_down", "db"), ("pm", "deg"))]
           + [f"dm_{c}" for c in labels] + ["dm_all", "dgm_all_db", "dpm_all_deg", "rho", "tail", "fit"]}
    out = {"members": n, "instants_s": [float(t) for t in instants_s],
           "linearised": int(np.nansum(_col(table, "fm_instants")[flown])) if "fm_instants" in table.column_names else None,
           "margins": {name: _margin_percentiles(v) for name, v in col.items()},
           "unstable": int(np.sum(col["dm_all"] == 0.0)),         # frozen unstable at its worst instant
           # the realisations' error on the measured response, each member's worst instant
           "fit": {"p50": float(np.nanmedian(col["fit"])), "max": float(np.nanmax(col["fit"])),
                   "members_over": [int(m) for m, f in zip(np.asarray(table.column("member").to_pylist())[flown],
                                                           col["fit"]) if f > FIT_LIMIT]}}
    met = np.ones(n, dtype=bool)
    for c in labels:          # NaN (not in control, or no instant linearised) fails
        met &= (col[f"gm_up_{c}_db"] >= GAIN_REQUIREMENT_DB) & (col[f"gm_down_{c}_db"] >= GAIN_REQUIREMENT_DB)
        met &= col[f"pm_{c}_deg"] >= PHASE_REQUIREMENT_DEG
    failing = int(n - met.sum())
    out["requirement"] = {"db": GAIN_REQUIREMENT_DB, "deg": PHASE_REQUIREMENT_DEG, "members": n, "failing": failing,
                          "confidence": met_with_confidence(n, failing, REQUIREMENT_FRACTION)}
    agreement = {}
    for c in labels:
        for d in ("up", "down"):
            td = f"gm_{d}_{c}_bounded_db"
            if td not in table.column_names:
                continue
            a, b = col[f"gm_{d}_{c}_db"], _col(table, td)[flown]
            censored = np.array([bool(v) for v in table.column(f"gm_{d}_{c}_bounded_censored").to_pylist()])[flown]
            both = np.isfinite(a) & np.isfinite(b) & ~censored
            if both.any():
                diff = a[both] - b[both]
                agreement[f"{d}_{c}"] = {"members": int(both.sum()), "median_db": float(np.median(diff)),
                                         "within": int(np.sum(np.abs(diff) <= AGREEMENT_DB))}
    out["agreement"] = agreement
    return out


GAIN_REQUIREMENT_DB = 6.0          # MIL-F-9490D's gain margin at the actuator input, one loop at a time
REQUIREMENT_FRACTION = 0.99        # the share of cases a requirement is to hold for


def met_with_confidence(members: int, failing: int, fraction: float) -> float:
    """The confidence that a requirement which ``failing`` of ``members`` independent members miss holds for at
    least ``fraction`` of all cases (order statistics, Hanson and Beard, NASA/TP-2010-216447): the binomial
    tail P(more than ``failing`` misses | each case misses with 1 - fraction); 1 - fraction^members when none
    misses (230 members for 99 % at 90 % confidence)."""
    from scipy.stats import binom
    if members <= 0:
        return 0.0
    return float(binom.cdf(members - failing - 1, members, fraction))


def margins_note(result: dict) -> List[str]:
    """A line under the margins' tables where a law has members out of control as they are: their margins' least
    and median are of the members in control (one out of control has none, and misses every requirement)."""
    flown = ("input_delay_margin", "sensor_latency_margin", "gain_margin_db")
    short = [f"{law} {r['in_control']} of {r['members']}" for law, r in result["laws"].items()
             if r["in_control"] < r["members"] and any(k in r for k in flown)]
    if not short:
        return []
    return ["", "The margins' least and median members are those in control as they fly (one out of control has no "
            "margin, and misses every requirement): " + ", ".join(short) + "."]


def gain_margin_lines(result: dict, labels) -> List[str]:
    """The gain margins' table: each input channel's and all of them at once, up and down, of the least and
    the median member [dB] (none where no law flew them)."""
    laws = {law: r["gain_margin_db"] for law, r in result["laws"].items() if r.get("gain_margin_db")}
    if not laws:
        return []
    channels = list(labels) + ["all"]
    lines = ["", "Gain margins at the actuators' input, bounded (in control over the whole run): the loop's gain "
             f"scaled up / down on one channel or on all, in {GAIN_STEP_DB:g}-dB steps to {GAIN_STEP_DB * GAIN_TOP:g} "
             "dB [dB], least / median member (a value at the end of the grid: at least that much); then "
             f"{GAIN_REQUIREMENT_DB:g} dB up and down on every channel, one at a time: the members that miss it, and the "
             f"confidence that it holds in {100 * REQUIREMENT_FRACTION:g} % of cases (order statistics).", "",
             "| law | " + " | ".join(f"{c}, up | {c}, down" for c in channels) + f" | {GAIN_REQUIREMENT_DB:g} dB: missed, "
             "confidence |", "|---|" + "---:|" * (2 * len(channels) + 1)]
    for law, g in laws.items():
        cells = [_fmt_least_median(g.get(f"{d}_{c}"), 1) for c in channels for d in ("up", "down")]
        req = result["laws"][law].get("gain_requirement")
        cells.append("-" if not req else f"{req['failing']} of {req['members']}, {100 * req['confidence']:.1f} %")
        lines.append(f"| {law} | " + " | ".join(cells) + " |")
    return lines


def frozen_margin_lines(result: dict, labels) -> List[str]:
    """The frozen loop's tables: its margins at the actuators' input with the 6 dB / 45 deg verdict, and its
    gain margins against the time-domain ones on the same members (none where no law flew them)."""
    laws = {law: r["frozen_margins"] for law, r in result["laws"].items() if r.get("frozen_margins")}
    if not laws:
        return []
    first = next(iter(laws.values()))
    at = ", ".join(f"{t:g}" for t in first["instants_s"])
    lines = ["", f"Frozen loop at the actuators' input (frequency domain; the first {first['members']} members, learning "
             f"frozen and the loop linearised at t = {at} s, the worst instant of each member): the loop broken at one "
             "channel with the others closed, gain margin up / down [dB] and phase margin [deg], and broken at all of "
             "them, the balanced disk margin alpha with its gain [dB] and phase [deg]; least / median member "
             "(inf: no crossing). Then "
             f"{GAIN_REQUIREMENT_DB:g} dB and {PHASE_REQUIREMENT_DEG:g} deg at every channel: the members that miss it, "
             f"and the confidence that it holds in {100 * REQUIREMENT_FRACTION:g} % of cases. Last, the realisations' "
             "error on the measured response (its largest over the response's peak, each member's worst instant): "
             f"median / largest, and the members over {100 * FIT_LIMIT:g} %, whose margins are not the loop's.", "",
             "| law | " + " | ".join(f"{c}: up / down / phase" for c in labels)
             + " | all: disk alpha / dB / deg | 6 dB, 45 deg: missed, confidence | realisation's error |",
             "|---|" + "---:|" * (len(labels) + 3)]
    for law, f in laws.items():
        m = f["margins"]
        cells = [f"{_fmt_lo(m[f'gm_up_{c}_db'])} / {_fmt_lo(m[f'gm_down_{c}_db'])} / {_fmt_lo(m[f'pm_{c}_deg'], 0)}"
                 for c in labels]
        cells.append(f"{_fmt_lo(m['dm_all'], 2)} / {_fmt_lo(m['dgm_all_db'])} / {_fmt_lo(m['dpm_all_deg'], 0)}")
        req = f["requirement"]
        cells.append(f"{req['failing']} of {req['members']}, {100 * req['confidence']:.1f} %")
        cells.append(_fmt_fit(f.get("fit")))
        lines.append(f"| {law} | " + " | ".join(cells) + " |")
    keys = [f"{d}_{c}" for c in labels for d in ("up", "down")]
    if any(f["agreement"] for f in laws.values()):
        lines += ["", "The frozen loop's gain margins against the time-domain ones on the same members (where the "
                  "time-domain margin is inside its grid): median of frozen minus time-domain [dB], and the members "
                  f"within {AGREEMENT_DB:g} dB.", "",
                  "| law | " + " | ".join(k.replace("_", ", ", 1) for k in keys) + " |", "|---|" + "---:|" * len(keys)]
        for law, f in laws.items():
            a = f["agreement"]
            lines.append(f"| {law} | " + " | ".join(
                f"{a[k]['median_db']:+.1f}; {a[k]['within']} of {a[k]['members']}" if k in a else "-" for k in keys) + " |")
    return lines


def _fmt_fit(fit: Optional[dict]) -> str:
    """The realisations' error: median / largest [%] and the members over ``FIT_LIMIT`` ("-": not recorded)."""
    if not fit:
        return "-"
    pct = lambda v: "> 1000 %" if v > 10.0 else f"{100 * v:.2g} %"        # noqa: E731
    members = fit["members_over"]
    named = f" ({', '.join(str(m) for m in members)})" if members else ""
    return f"{pct(fit['p50'])} / {pct(fit['max'])}; {len(members)}{named} over {100 * FIT_LIMIT:g} %"


def _fmt_lo(p: dict, digits: int = 1) -> str:
    """A margin's least / median member (inf: no crossing)."""
    if not p or p.get("count", 0) == 0:
        return "-"
    fmt = lambda v: "inf" if v == math.inf else f"{v:.{digits}f}"        # noqa: E731
    return f"{fmt(p['min'])} ({fmt(p['p50'])})"


def _fmt_least_median(p: Optional[dict], digits: int, scale: float = 1.0) -> str:
    """``least / median`` of percentiles ``p`` times ``scale``, ``digits`` decimals ("-": none)."""
    if not p or p.get("min") is None:
        return "-"
    return f"{scale * p['min']:.{digits}f} / {scale * p['p50']:.{digits}f}"


def fault_row(table, metric: str) -> dict:
    """A fault case's numbers of one law: members in control and ``metric`` (the system's ``fault_metric``)."""
    n = table.num_rows
    return {"members": n, "in_control": int(n - _col(table, "departed").sum()), "peak_after_fault": percentiles(_col(table, metric))}


def _system_markdown(result: dict) -> List[str]:
    """The class's table of the laws: each of the system's metrics, median / 99th / worst."""
    keys = result["metric_keys"]
    lines = [f"# Comparison: {result['campaign']} ({result['system']}), {result['members']} members", "",
             "Same members under every law; median / 99th percentile / worst member.", "",
             "| law | in control | passed | " + " | ".join(keys) + " |", "|---|---:|---:|" + "---:|" * len(keys)]
    for law, r in result["laws"].items():
        lines.append(f"| {law} | {r['in_control']}/{r['members']} | {r['passed']} | "
                     + " | ".join(_fmt_g(r[k]) for k in keys) + " |")
    margins = [(k, name) for k, name in (("input_delay_margin", "input delay"), ("sensor_latency_margin", "sensor latency"))
               if any(k in r for r in result["laws"].values())]
    if margins:
        lines += ["", "Time-delay margins, bounded (in control over the whole run) [ms]: least / median member (a margin at "
                  "the end of its grid, campaign.tdm_max_extra_steps control periods, is at least that much).", "",
                  "| law | " + " | ".join(name for _, name in margins) + " |", "|---|" + "---:|" * len(margins)]
        for law, r in result["laws"].items():
            lines.append(f"| {law} | " + " | ".join(_fmt_least_median(r.get(k), 0, 1e3) for k, _ in margins) + " |")
    lines += margins_note(result)
    lines += gain_margin_lines(result, result.get("input_labels", ()))
    lines += frozen_margin_lines(result, result.get("input_labels", ()))
    if result.get("faults"):
        lines += ["", f"Fault cases at {FAULT_TIME_S:g} s: members in control, and the peak error after the fault "
                  "(median / 99th / worst).", "", "| case | " + " | ".join(result["laws"]) + " |",
                  "|---|" + "---:|" * len(result["laws"])]
        for case, rows in result["faults"].items():
            lines.append(f"| {case} | " + " | ".join(f"{r['in_control']}/{r['members']}: {_fmt_g(r['peak_after_fault'])}"
                                                   for r in rows.values()) + " |")
    return lines


def _fmt_g(p: Optional[dict]) -> str:
    """median / 99th / worst in 3 significant digits (a system's metrics span decades)."""
    if not p or p.get("p50") is None:
        return "-"
    return " / ".join("-" if p.get(k) is None else f"{p[k]:.3g}" for k in ("p50", "p99", "max"))


def markdown(result: dict, system=None) -> str:
    """The comparison's tables (``comparison.md``): the system's own (``System.compare_markdown``), else
    each of its metrics' median, 99th percentile and worst member."""
    if system is not None and system.compare_markdown is not None:
        return "\n".join(system.compare_markdown(result, _resilience_lines(result), FAULT_TIME_S)) + "\n"
    return "\n".join(_system_markdown(result) + _resilience_lines(result)) + "\n"


def _resilience_lines(result: dict) -> List[str]:
    if not result.get("resilience"):
        return []
    res = result["resilience"]
    lines = ["", f"Members in control / passing the criteria against {res['key']} ({res['runs']} members a point):", "",
             "| law | " + " | ".join(str(v) for v in res["values"]) + " |", "|---|" + "---:|" * len(res["values"])]
    for law, points in res["laws"].items():
        lines.append(f"| {law} | " + " | ".join(f"{p['in_control']} / {p['passed']}" for p in points) + " |")
    return lines


def write(root: Path, result: dict, system=None) -> List[Path]:
    """comparison.json and comparison.md (``markdown``; ``system``: the campaign's) in ``root``."""
    clean = finite_or_none(result)
    (root / "comparison.json").write_text(json.dumps(clean, indent=1, allow_nan=False))
    (root / "comparison.md").write_text(markdown(result, system))
    return [root / "comparison.json", root / "comparison.md"]


def plots(root: Path, tables: Dict[str, object], envelopes: Dict[str, Optional[np.ndarray]], trace_dt: float,
          resilience: Optional[dict], system) -> List[Path]:
    """Per-law distributions (``system.compare_plots``, else its first four metrics), envelopes of its
    error trace over time (``system.trace_label``), and in-control against the sweep."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    from smrac_ros.campaign.runner import ENVELOPE_EDGES
    out = root / "plots"
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    metrics = system.compare_plots or tuple((k, k) for k in system.metric_keys[:4])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for ax, (name, label) in zip(axes.ravel(), metrics):
        values = {law: _col(t, name) for law, t in tables.items()}
        finite = np.concatenate([v[np.isfinite(v)] for v in values.values()]) if values else np.zeros(0)
        if finite.size and finite.max() > 0:
            lo = max(finite[finite > 0].min(), 1e-4) if (finite > 0).any() else 1e-4
            bins = np.geomspace(lo, finite.max() * 1.01, 40)
            for law, v in values.items():
                ax.hist(v[np.isfinite(v)], bins=bins, histtype="step", label=law, linewidth=1.5)
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("members")
    axes[0, 0].legend()
    fig.suptitle("per-law distributions (same members, same noise)")
    paths.append(save_png(fig, out / "compare_distributions.png", dpi=110))

    fig, ax = plt.subplots(figsize=(9, 4.5))
    centres = np.concatenate([[0.0], np.sqrt(ENVELOPE_EDGES[1:-1] * ENVELOPE_EDGES[2:])])
    for j, (law, env) in enumerate(envelopes.items()):
        if env is None:
            continue
        worst_axis = env.sum(axis=1)                       # (T, bins): the trace's axes' samples together
        cdf = np.cumsum(worst_axis, axis=1) / np.maximum(worst_axis.sum(axis=1, keepdims=True), 1)
        t = np.arange(env.shape[0]) * trace_dt
        for q, style in ((0.5, "-"), (0.99, "--")):
            idx = np.argmax(cdf >= q, axis=1)
            ax.plot(t, centres[idx], style, color=f"C{j}", label=f"{law} {'median' if q == 0.5 else '99 %'}")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(system.trace_label or f"|{system.name} error| [{system.error_unit}]")
    ax.legend(ncol=2, fontsize=8)
    ax.set_title("envelopes")
    paths.append(save_png(fig, out / "compare_envelopes.png", dpi=110))

    if resilience:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for j, (law, points) in enumerate(resilience["laws"].items()):
            color = f"C{j}"
            ax.plot(resilience["values"], [100.0 * p["passed"] / p["members"] for p in points], "o-", color=color,
                    label=f"{law}: pass")
            ax.plot(resilience["values"], [100.0 * p["in_control"] / p["members"] for p in points], "s--",
                    color=color, alpha=0.6, label=f"{law}: in control")
        ax.set_xlabel(resilience["key"])
        ax.set_ylabel("members [%]")
        ax.legend()
        ax.grid(alpha=0.3)
        paths.append(save_png(fig, out / "compare_resilience.png", dpi=110))
    return paths
