"""Summary statistics on small hand-computed tables."""

from __future__ import annotations

import math

import pytest

from marl_tsc.stats import ci_text, describe, paired, paired_differences, summarize, t_quantile_975


def test_t_quantiles_match_tables():
    assert t_quantile_975(1) == pytest.approx(12.706, abs=1e-3)
    assert t_quantile_975(4) == pytest.approx(2.776, abs=2e-3)
    assert t_quantile_975(10) == pytest.approx(2.228, abs=1e-3)
    assert t_quantile_975(99) == pytest.approx(1.984, abs=1e-3)


def test_describe_by_hand():
    s = describe([1.0, 2.0, 3.0, 4.0, 5.0])
    assert s["mean"] == 3.0 and s["median"] == 3.0
    assert s["std"] == pytest.approx(math.sqrt(2.5))
    assert (s["q1"], s["q3"]) == (2.0, 4.0)
    half = 2.776445 * math.sqrt(2.5) / math.sqrt(5)
    assert s["ci95_low"] == pytest.approx(3.0 - half, abs=1e-3)
    assert s["ci95_high"] == pytest.approx(3.0 + half, abs=1e-3)


def test_summarize_groups_rows():
    rows = [
        {"controller": "a", "demand": "P1", "q": 1.0},
        {"controller": "a", "demand": "P1", "q": 3.0},
        {"controller": "b", "demand": "P1", "q": 10.0},
    ]
    out = summarize(rows, ["q"], by=("controller", "demand"))
    assert [(r["controller"], r["n"], r["mean"]) for r in out] == [("a", 2.0, 2.0), ("b", 1.0, 10.0)]


def test_paired_differences_use_the_same_seeds():
    rows = [
        {"controller": "ref", "demand": "P1", "seed": 0, "q": 10.0},
        {"controller": "ref", "demand": "P1", "seed": 1, "q": 20.0},
        {"controller": "ref", "demand": "P1", "seed": 2, "q": 30.0},
        {"controller": "x", "demand": "P1", "seed": 0, "q": 8.0},
        {"controller": "x", "demand": "P1", "seed": 1, "q": 17.0},
        {"controller": "x", "demand": "P1", "seed": 2, "q": 26.0},
    ]
    (out,) = paired(rows, ["q"], reference="ref")
    assert out["mean_diff"] == pytest.approx(-3.0)  # diffs -2, -3, -4
    assert out["improvement_pct"] == pytest.approx(100 * 3 / 20)
    half = 4.302653 * 1.0 / math.sqrt(3)
    assert out["ci95_low"] == pytest.approx(-3.0 - half, abs=1e-4)


def test_paired_differences_use_the_common_keys_and_print_signed():
    diff = paired_differences({1: 3.0, 2: 5.0, 3: 1.0}, {1: 1.0, 2: 4.0, 4: 9.0})  # keys 1 and 2
    assert diff["n"] == 2 and diff["mean"] == 1.5
    assert ci_text(diff) == f"+1.5 [{diff['ci95_low']:+.1f}, {diff['ci95_high']:+.1f}]"
    assert ci_text({"mean": -0.04, "ci95_low": -1.26, "ci95_high": 1.0}) == "-0.0 [-1.3, +1.0]"
    with pytest.raises(ValueError, match="at least one value"):
        paired_differences({1: 1.0}, {2: 1.0})
