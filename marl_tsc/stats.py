"""Summary statistics of evaluation rows: per-group summaries and paired differences.

Confidence intervals are two-sided 95% Student-t intervals of the mean. Paired differences
compare two controllers run by run on the same seeds (common random numbers), which removes the
run-to-run variation of the arrivals from the comparison.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

Z975 = 1.959963984540054


def t_quantile_975(dof: int) -> float:
    """0.975 quantile of Student's t with ``dof`` degrees of freedom (Cornish-Fisher expansion;
    error below 1e-3 for dof >= 3, exact for large dof). 12.706 and 4.303 for 1 and 2 dof."""
    if dof < 1:
        return math.nan
    exact = {1: 12.706204736, 2: 4.302652730}
    if dof in exact:
        return exact[dof]
    z, v = Z975, float(dof)
    return (
        z
        + (z**3 + z) / (4 * v)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * v**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * v**3)
        + (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / (92160 * v**4)
    )


def describe(values: Sequence[float]) -> dict[str, float]:
    """n, mean, std (ddof 1), median, q1, q3, min, max and the 95% CI of the mean."""
    x = np.asarray(values, dtype=float)
    n = len(x)
    if n == 0:
        raise ValueError("describe() needs at least one value")
    std = float(x.std(ddof=1)) if n > 1 else math.nan
    half = t_quantile_975(n - 1) * std / math.sqrt(n) if n > 1 else math.nan
    mean = float(x.mean())
    return {
        "n": float(n),
        "mean": mean,
        "std": std,
        "median": float(np.median(x)),
        "q1": float(np.percentile(x, 25)),
        "q3": float(np.percentile(x, 75)),
        "min": float(x.min()),
        "max": float(x.max()),
        "ci95_low": mean - half,
        "ci95_high": mean + half,
    }


def paired_differences(ours: Mapping[Any, float], theirs: Mapping[Any, float]) -> dict[str, float]:
    """:func:`describe` of ``ours[k] - theirs[k]`` over the keys both have (the runs or seeds of
    common random numbers); ValueError when they have none in common."""
    common = sorted(set(ours) & set(theirs))
    return describe([ours[k] - theirs[k] for k in common])


def ci_text(summary: Mapping[str, float]) -> str:
    """``"+1.2 [-0.3, +2.7]"``: a :func:`describe` result's mean and 95% CI, signed, one decimal."""
    return f"{summary['mean']:+.1f} [{summary['ci95_low']:+.1f}, {summary['ci95_high']:+.1f}]"


def summarize(rows: Iterable[dict], metrics: Sequence[str], by: Sequence[str]) -> list[dict]:
    """One row per group (keys ``by``) and metric, with :func:`describe`'s columns."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[tuple(row[k] for k in by)].append(row)
    out = []
    for key in sorted(groups):
        for metric in metrics:
            stats = describe([float(r[metric]) for r in groups[key]])
            out.append({**dict(zip(by, key, strict=True)), "metric": metric, **stats})
    return out


def paired(rows: Iterable[dict], metrics: Sequence[str], reference: str, pair_on: str = "seed") -> list[dict]:
    """Controller minus ``reference`` on the same demand and seed, for every other controller.

    Columns: controller, demand, metric, n pairs, mean_diff with its 95% CI, and
    ``improvement_pct`` = 100 x (reference mean - controller mean) / reference mean (positive:
    the controller is lower, i.e. better for queue, wait and time loss).
    """
    table: dict[tuple[str, str], dict] = defaultdict(dict)
    for row in rows:
        table[(row["controller"], row["demand"])][row[pair_on]] = row
    out = []
    for (controller, demand), runs in sorted(table.items()):
        ref = table.get((reference, demand))
        if controller == reference or not ref:
            continue
        common = sorted(set(runs) & set(ref))
        if not common:
            continue
        for metric in metrics:
            ours = np.array([float(runs[s][metric]) for s in common])
            theirs = np.array([float(ref[s][metric]) for s in common])
            diff = describe(ours - theirs)
            ref_mean = float(theirs.mean())
            out.append(
                {
                    "controller": controller,
                    "reference": reference,
                    "demand": demand,
                    "metric": metric,
                    "n": float(len(common)),
                    "mean_diff": diff["mean"],
                    "ci95_low": diff["ci95_low"],
                    "ci95_high": diff["ci95_high"],
                    "improvement_pct": 100.0 * (ref_mean - float(ours.mean())) / ref_mean
                    if ref_mean
                    else math.nan,
                }
            )
    return out
