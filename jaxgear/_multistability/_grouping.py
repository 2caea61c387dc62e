"""Settled ensemble members grouped into distinct attractors by their Poincare-section
signature (host side, NumPy).

Two members belong to one attractor when they have the same motion class and:

- periodic, the same period `p` and the same `p` section points: every point of one lies
  within `tolerance` of a point of the other, each state measured against the larger of
  the two members' own ranges of that state over the kept window (so the test is relative
  to the orbit's size, whatever its units);
- not periodic (quasi-periodic, chaotic, unsettled), the ranges of every state over the
  kept window overlap by more than half of the narrower one.

How it can fail: two distinct periodic orbits that pass within `tolerance` of each other
at every section point merge; a member still converging at the end of the transient forms
a group of its own (the search then merges groups whose orbits refined by shooting
coincide, and reports members that never settled as `unsettled`); two distinct chaotic
attractors whose ranges overlap merge.
"""

from __future__ import annotations

import numpy as np


KIND_FAILED, KIND_PERIODIC, KIND_QUASI_PERIODIC, KIND_CHAOTIC, KIND_UNSETTLED, KIND_APERIODIC = (
    range(6)
)
KIND_LABELS = ("failed", "periodic", "quasi-periodic", "chaotic", "unsettled", "aperiodic")
"""Motion classes of a member (`KIND_LABELS[kind]`); `aperiodic`: not periodic, and no
Lyapunov exponent was computed to tell the rest apart."""


def motion_kinds(period, exponent, ok, chaos_threshold: float) -> np.ndarray:
    """The class of each member from its period (0: none found) and its largest Lyapunov
    exponent per forcing period (NaN: not computed), as `classify_motion` names them."""
    period, exponent, ok = np.asarray(period), np.asarray(exponent), np.asarray(ok)
    kind = np.where(
        np.isnan(exponent),
        KIND_APERIODIC,
        np.where(
            exponent > chaos_threshold,
            KIND_CHAOTIC,
            np.where(exponent < -chaos_threshold, KIND_UNSETTLED, KIND_QUASI_PERIODIC),
        ),
    )
    kind = np.where(period > 0, KIND_PERIODIC, kind)
    return np.where(ok, kind, KIND_FAILED).astype(int)


def _scale(range_a: np.ndarray, range_b: np.ndarray) -> np.ndarray:
    scale = np.maximum(range_a, range_b)
    floor = 1e-9 * max(float(np.max(scale)), 1e-300)
    return np.maximum(scale, floor)


def same_attractor(a: dict, b: dict, tolerance: float) -> bool:
    """Whether members `a` and `b` (dicts of `kind`, `period`, `points (p, n)`, `low (n,)`,
    `high (n,)`) lie on one attractor (see the module)."""
    if a["kind"] != b["kind"] or a["kind"] == KIND_FAILED:
        return False
    if a["kind"] == KIND_PERIODIC:
        if a["period"] != b["period"]:
            return False
        scale = _scale(a["high"] - a["low"], b["high"] - b["low"])
        pa, pb = a["points"] / scale, b["points"] / scale
        gaps = np.max(np.abs(pa[:, None, :] - pb[None, :, :]), -1)  # (p, p)
        return bool(max(np.max(np.min(gaps, 1)), np.max(np.min(gaps, 0))) < tolerance)
    overlap = np.minimum(a["high"], b["high"]) - np.maximum(a["low"], b["low"])
    narrower = np.minimum(a["high"] - a["low"], b["high"] - b["low"])
    wide = narrower > 1e-12 * max(float(np.max(narrower)), 1e-300)
    return bool(np.all(overlap[wide] > 0.5 * narrower[wide]))


def group_members(members: list[dict], tolerance: float) -> np.ndarray:
    """Labels `(member,)`: each member joins the first group whose first member it matches
    (`same_attractor`), else starts a group; failed members get -1. Groups are numbered in
    the order of their first members, so the group of member 0 (the start from rest) is 0
    when member 0 succeeded."""
    labels = np.full(len(members), -1)
    leaders: list[int] = []
    for m, member in enumerate(members):
        if member["kind"] == KIND_FAILED:
            continue
        for g, leader in enumerate(leaders):
            if same_attractor(member, members[leader], tolerance):
                labels[m] = g
                break
        else:
            labels[m] = len(leaders)
            leaders.append(m)
    return labels


def wilson_interval(count: int, total: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion `count / total` at
    `confidence`."""
    from statistics import NormalDist

    if total <= 0:
        return (0.0, 1.0)
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = count / total
    centre = (p + z**2 / (2 * total)) / (1 + z**2 / total)
    half = z / (1 + z**2 / total) * np.sqrt(p * (1 - p) / total + z**2 / (4 * total**2))
    low = 0.0 if count == 0 else max(0.0, float(centre - half))
    high = 1.0 if count == total else min(1.0, float(centre + half))
    return (low, high)
