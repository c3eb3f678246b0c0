"""bench/smrac_targets.py judges each of the incremental SMRAC's targets against the best baseline of its column."""

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _targets_module():
    spec = importlib.util.spec_from_file_location("smrac_targets", REPO / "bench" / "smrac_targets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _stats(p50, p99, lo=None):
    return {"min": p50 if lo is None else lo, "p50": p50, "p99": p99}


def _law(peak, final, rate, margin, learned=0.0, in_control=10):
    return {"members": 10, "in_control": in_control, "peak": _stats(*peak), "final": _stats(final, final),
            "surface_rate_rms": _stats(*rate), "rate_limit_time": _stats(0.0, 0.0),
            "input_delay_margin": _stats(margin, margin, margin), "sensor_latency_margin": _stats(margin, margin, margin),
            "B_hat_error_smaller_at_end": learned}


def _comparison(candidate):
    return {"campaign": "t", "members": 10,
            "laws": {"indi": _law((4.0, 6.0), 0.10, (7.0, 8.0), 0.15), "l1": _law((4.5, 5.5), 0.12, (9.0, 9.5), 0.21),
                     "incremental_smrac": candidate},
            "resilience": {"key": "perturbation.fraction", "values": [0.6],
                           "laws": {"indi": [{"in_control": 9}], "l1": [{"in_control": 8}],
                                    "incremental_smrac": [{"in_control": 9}]}},
            "faults": {"aileron at 30 %": {
                "indi": {"in_control": 10, "peak_after_fault": _stats(10.0, 20.0)},
                "l1": {"in_control": 10, "peak_after_fault": _stats(12.0, 25.0)},
                "incremental_smrac": {"in_control": 10, "peak_after_fault": _stats(9.0, 19.0)}}}}


def _verdicts(candidate):
    m = _targets_module()
    return {row[0]: row[3] for row in m.targets(_comparison(candidate), "incremental_smrac", ["indi", "l1"])}


def test_each_column_is_judged_against_its_own_best_baseline():
    # peak: median best is INDI's 4.0, 99th percentile best is L1's 5.5; margin: L1's 210 ms is the best minimum
    v = _verdicts(_law((4.0, 5.6), 0.14, (7.0, 8.0), 0.21, learned=0.96))
    assert v["peak attitude error, median"] == "holds"
    assert v["peak attitude error, 99th percentile"] == "MISSED"            # 5.6 > L1's 5.5
    assert v["final error (last 2 s), median (<= 1.5x, <= 0.2 deg)"] == "holds"     # 0.14 <= 1.5 x 0.10
    assert v["surface-rate RMS, median"] == "holds"
    assert v["input-delay margin, minimum (>= 200 ms)"] == "holds"
    assert v["in control at perturbation.fraction 0.6"] == "holds"
    assert v["fault: aileron at 30 %, in control"] == "holds"
    assert v["fault: aileron at 30 %, peak after, median"] == "holds"
    assert v["fault: aileron at 30 %, peak after, 99th percentile"] == "holds"    # 19 <= INDI's 20
    assert v["|B_hat - B_true| smaller at the end (>= 95 %)"] == "holds"


@pytest.mark.parametrize("final, margin, learned, missed", [
    (0.16, 0.21, 0.96, ["final error (last 2 s), median (<= 1.5x, <= 0.2 deg)"]),     # > 1.5 x 0.10
    (0.10, 0.19, 0.96, ["input-delay margin, minimum (>= 200 ms)",                    # below the 200 ms floor
                        "sensor-latency margin, minimum (>= 200 ms)"]),
    (0.10, 0.21, 0.94, ["|B_hat - B_true| smaller at the end (>= 95 %)"]),
])
def test_the_absolute_floors_hold_even_where_the_baselines_are_worse(final, margin, learned, missed):
    v = _verdicts(_law((3.0, 5.0), final, (6.0, 7.0), margin, learned))
    assert sorted(k for k, verdict in v.items() if verdict == "MISSED") == sorted(missed)


def test_the_command_prints_every_comparison_and_the_count(tmp_path, capsys):
    m = _targets_module()
    path = tmp_path / "comparison.json"
    path.write_text(json.dumps(_comparison(_law((4.0, 5.5), 0.10, (7.0, 8.0), 0.21, learned=0.96))))
    assert m.main(["--structured", str(path), "--mems", str(path)]) == 0
    out = capsys.readouterr().out
    assert "structured plant" in out and "MEMS" in out
    assert "19 of 19 targets hold" in out


def test_a_miss_smaller_than_the_rounding_is_printed_with_the_digits_that_show_it():
    m = _targets_module()
    rows = {row[0]: row for row in m.targets(_comparison(_law((4.0012, 5.5), 0.10, (7.0, 8.0), 0.21)),
                                              "incremental_smrac", ["indi", "l1"])}
    _, mine, best, verdict = rows["peak attitude error, median"]        # 4.0012 against INDI's 4.0
    assert verdict == "MISSED" and mine == "4.001 deg" and best.startswith("4.000 deg")
    _, mine, best, verdict = rows["peak attitude error, 99th percentile"]          # a tie stays at two digits
    assert verdict == "holds" and mine == "5.50 deg" and best.startswith("5.50 deg")
