"""Postures to step through: detected pairs of one pinch type, spread over the detected set.

A designer asks "which pinches can this hand make?", and one example per pinch type (see
:mod:`handpinch.viz.pairs`) answers it for one pair. :func:`posture_set` collects many pairs the
detector itself accepts (its own pair search, as for the examples) over every partner and span
asked for, and keeps ``n`` of them by farthest-point sampling over both fingertips' positions,
so the frames cover the detected workspace instead of crowding where detections are dense.
Each :class:`Posture` carries what a frame shows: the configuration, the two contacting
phalanges, the contact points and the joint values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NotFoundError, OptionError, ResultsError
from ..hand import Hand
from ..kinematics import configuration, sample_digit
from ..results import Evaluation
from .pairs import _pair_of_digits, _pairs, _pick_span

# Pairs kept before the farthest-point sampling (drawn at random), and reference
# configurations searched per (partner, span) combination at least.
_MAX_PAIRS = 20_000
_MIN_CANDIDATES = 16


@dataclass(frozen=True)
class Posture:
    """One detected pair, with what a frame of the posture browser draws.

    Attributes
    ----------
    pinch, reference, partner : pinch type and the two digits.
    span_hl : span in hand lengths (lateral and tip pinch), else None.
    reference_index, partner_index : flat grid indices of the two configurations.
    segment : the partner's phalanx touched (lateral pinch: 0 is the proximal one), else None.
    q : full Pinocchio configuration with both digits posed (others at ``hand.q0``).
    reference_joints, partner_joints : joint name -> value (radians, or model units for a
        prismatic joint) of each digit's configuration.
    reference_phalanx, partner_phalanx : (2, 3) ends of the contacting phalanges, hand frame.
    contact : (2, 3) the contact point on each digit, hand frame (fingertips; for lateral
        pinch the point of the index phalanx nearest the thumb tip).
    """

    pinch: str
    reference: str
    partner: str
    span_hl: float | None
    reference_index: int
    partner_index: int
    segment: int | None
    q: np.ndarray
    reference_joints: dict[str, float]
    partner_joints: dict[str, float]
    reference_phalanx: np.ndarray
    partner_phalanx: np.ndarray
    contact: np.ndarray

    def title(self) -> str:
        """One line: pinch, digits, configuration indices, span and phalanx."""
        span = "" if self.span_hl is None else f" at span {self.span_hl:g} HL"
        seg = "" if self.segment is None else f", on {self.partner} phalanx {self.segment + 1}"
        return (f"{self.pinch} pinch: {self.reference} #{self.reference_index} with "
                f"{self.partner} #{self.partner_index}{span}{seg}")

    def joint_lines(self) -> list[str]:
        """One line per digit with its joint values in degrees."""
        return [f"{digit}: " + ", ".join(f"{name} {np.degrees(v):.0f}°" for name, v in joints.items())
                for digit, joints in ((self.reference, self.reference_joints),
                                      (self.partner, self.partner_joints))]


def farthest_points(features: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` rows of ``features`` spread out by greedy farthest-point sampling.

    The first pick is the row nearest the mean (the most typical one); each next pick is the
    row farthest from all picked so far, so any prefix of the result covers the set evenly.
    """
    features = np.asarray(features, dtype=float)
    m = features.shape[0]
    if m == 0 or n <= 0:
        return np.zeros(0, dtype=np.int64)
    first = int(np.argmin(np.linalg.norm(features - features.mean(axis=0), axis=1)))
    picked = [first]
    dist = np.linalg.norm(features - features[first], axis=1)
    for _ in range(min(n, m) - 1):
        k = int(np.argmax(dist))
        if dist[k] <= 0:  # only repeats of picked rows are left
            break
        picked.append(k)
        dist = np.minimum(dist, np.linalg.norm(features - features[k], axis=1))
    return np.asarray(picked, dtype=np.int64)


def posture_set(
    hand: Hand,
    evaluation: Evaluation,
    pinch: str,
    partner: str | None = None,
    span_hl: float | None = None,
    n: int = 50,
    *,
    seed: int = 0,
) -> list[Posture]:
    """Up to ``n`` detected pairs of ``pinch`` spread over the detected set.

    Parameters
    ----------
    pinch : ``alignment``, ``no_thumb``, ``lateral`` or ``tip``.
    partner : one partner digit, or None for every partner with detections.
    span_hl : one span in hand lengths (lateral, tip), or None for every span with detections.
    n : largest number of postures.

    Returns
    -------
    Postures ordered by partner and span, each group in farthest-point order.

    Raises
    ------
    NotFoundError
        The pinch, partner or span is not in the results (the message lists the valid ones).
    ResultsError
        Nothing was detected there.
    """
    if int(n) < 1:
        raise OptionError("postures", f"must be at least 1, got {n}")
    result = evaluation.pinches.get(pinch)
    if result is None:
        raise NotFoundError("pinch type in the results", pinch, evaluation.pinches)
    if result.not_applicable or not result.digits:
        raise ResultsError(None, f"{pinch} pinch is not applicable to {evaluation.hand}: {result.not_applicable}")
    reference, first = _pair_of_digits(result, pinch, partner)
    partners = [first] if partner is not None else [d for d in result.digits if d != reference
                                                    and result.digits[d].detected]
    ref, ref_d = result.digits[reference], hand.digit(reference)
    ref_s = sample_digit(hand, ref_d, ref.grid, frames=[ref_d.distal, ref_d.tip])
    rng = np.random.default_rng(seed)
    combos = []  # (partner, span index or None, ref indices, partner indices)
    for finger in partners:
        part = result.digits[finger]
        if result.spans is not None and ref.by_span is not None and part.by_span is not None:
            spans = ([_pick_span(pinch, result.spans, part.by_span, span_hl, finger)] if span_hl is not None
                     else np.flatnonzero(part.by_span.any(axis=1)).tolist())
            for s in spans:
                ref_mask = ref.by_span[s] & ref.by_partner.get(finger, np.ones_like(ref.mask))
                combos.append((finger, s, np.flatnonzero(ref_mask), np.flatnonzero(part.by_span[s])))
        else:
            combos.append((finger, None, np.flatnonzero(ref.by_partner.get(finger, ref.mask)),
                           np.flatnonzero(part.mask)))
    combos = [c for c in combos if c[2].size and c[3].size]
    if not combos:
        raise ResultsError(None, f"nothing detected for {pinch} pinch"
                                 + (f" with {partner}" if partner else "") + " in these results")
    per_combo = max(_MIN_CANDIDATES, -(-4 * int(n) // len(combos)))
    hl = hand.hand_length
    rows, samples = [], {}
    for c, (finger, s, ref_idx, part_idx) in enumerate(combos):
        part_d = hand.digit(finger)
        if finger not in samples:
            frames = [part_d.distal, part_d.tip, *(part_d.points if pinch == "lateral" else ())]
            samples[finger] = sample_digit(hand, part_d, result.digits[finger].grid,
                                           frames=list(dict.fromkeys(frames)))
        part_s = samples[finger]
        pool = ref_idx if ref_idx.size <= _MAX_PAIRS else np.sort(rng.choice(ref_idx, _MAX_PAIRS, replace=False))
        tries = pool[farthest_points(ref_s.tip[pool] / hl, per_combo)]
        span = None if s is None or result.spans is None else float(result.spans[s])
        found = _pairs(pinch, result, ref_s, part_s, part_d, tries, part_idx, span, hl, segments=True)
        if found.shape[0]:
            rows.append(np.column_stack([np.full(found.shape[0], c), tries[found[:, 0]],
                                         part_idx[found[:, 1]], found[:, 2]]))
    if not rows:
        raise ResultsError(None, f"no pair found for {pinch} pinch among the detected configurations "
                                 "(were the results computed for this hand?)")
    pairs = np.concatenate(rows)
    if pairs.shape[0] > _MAX_PAIRS:
        pairs = pairs[np.sort(rng.choice(pairs.shape[0], _MAX_PAIRS, replace=False))]
    part_tips = np.empty((pairs.shape[0], 3))
    for c in np.unique(pairs[:, 0]):
        rows_c = pairs[:, 0] == c
        part_tips[rows_c] = samples[combos[c][0]].tip[pairs[rows_c, 2]]
    features = np.column_stack([ref_s.tip[pairs[:, 1]], part_tips]) / hl
    chosen = pairs[farthest_points(features, int(n))]
    order = np.lexsort((np.arange(chosen.shape[0]), chosen[:, 0]))  # by combination, then spread
    return [_posture(hand, result, pinch, reference, ref_s, combos[c][0], samples[combos[c][0]],
                     combos[c][1], int(t), int(j), int(k)) for c, t, j, k in chosen[order]]


def _posture(hand, result, pinch, reference, ref_s, finger, part_s, s, t, j, k) -> Posture:
    ref, part = result.digits[reference], result.digits[finger]
    ref_d, part_d = hand.digit(reference), hand.digit(finger)
    q = configuration(hand, ref_d, ref.grid.angles(t))
    q = configuration(hand, part_d, part.grid.angles(j), q)
    ref_phalanx = np.stack([ref_s.distal[t], ref_s.tip[t]])
    if pinch == "lateral" and k >= 0:
        a, b = (part_s.positions[part_d.points[i]][j] for i in (k, k + 1))
        ab = b - a
        u = float(np.clip(np.dot(ref_s.tip[t] - a, ab) / max(float(np.dot(ab, ab)), 1e-30), 0.0, 1.0))
        part_phalanx, contact = np.stack([a, b]), np.stack([ref_s.tip[t], a + u * ab])
    else:
        part_phalanx = np.stack([part_s.distal[j], part_s.tip[j]])
        contact = np.stack([ref_s.tip[t], part_s.tip[j]])
    return Posture(
        pinch, reference, finger, None if s is None or result.spans is None else float(result.spans[s]), t, j,
        k if k >= 0 else None, q,
        dict(zip(ref.grid.joints, map(float, ref.grid.angles(t)), strict=True)),
        dict(zip(part.grid.joints, map(float, part.grid.angles(j)), strict=True)),
        ref_phalanx.copy(), part_phalanx.copy(), contact.copy(),
    )
