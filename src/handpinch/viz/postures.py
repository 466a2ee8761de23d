"""Postures to step through: detected pairs of one pinch type, spread over the detected set.

A designer asks "which pinches can this hand make?", and one example per pinch type (see
:mod:`handpinch.viz.pairs`) answers it for one pair. :func:`posture_set` collects many pairs the
detector itself accepts (its own pair search, as for the examples) over every partner and span
asked for, and keeps ``n`` of them by farthest-point sampling over both fingertips' positions,
so the frames cover the detected workspace instead of crowding where detections are dense.
Results of the converged measure hold their pairs already: each detected sample with the
partner configuration that proves it (:mod:`handpinch.viz.proven`), so those are the pairs,
spread the same way. Each :class:`Posture` carries what a frame shows: the configuration, the
two contacting phalanges, the contact points and the joint values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NotFoundError, OptionError, ResultsError
from ..hand import Hand
from ..kinematics import configuration, frame_positions, sample_digit
from ..results import Evaluation, PinchResult
from .pairs import _pair_of_digits, _pairs, _pick_span, describe_pair
from .proven import nearest_segment, proven_pairs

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
    reference_index, partner_index : flat grid indices of the two configurations (paper
        measure); under the converged measure the sample index on the sampled side and None on
        the side whose configuration the search found.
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
    reference_index: int | None
    partner_index: int | None
    segment: int | None
    q: np.ndarray
    reference_joints: dict[str, float]
    partner_joints: dict[str, float]
    reference_phalanx: np.ndarray
    partner_phalanx: np.ndarray
    contact: np.ndarray
    measure: str = "paper"

    def title(self) -> str:
        """One line: pinch, digits, configuration indices, span and phalanx."""
        span = "" if self.span_hl is None else f" at span {self.span_hl:g} HL"
        seg = "" if self.segment is None else f", on {self.partner} phalanx {self.segment + 1}"
        pair = describe_pair(self.reference, self.reference_index, self.partner, self.partner_index,
                             self.measure)
        return f"{self.pinch} pinch: {pair}{span}{seg}"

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

    Paper-measure results get their pairs from the detector's own pair search; converged
    results are their stored proofs (each detected sample with its ``partner_q``).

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
    combos = [c for c in _combinations(result, pinch, reference, partners, span_hl) if c[2].any() or c[3].any()]
    if not combos:
        raise ResultsError(None, f"nothing detected for {pinch} pinch"
                                 + (f" with {partner}" if partner else "") + " in these results")
    rng = np.random.default_rng(seed)
    if result.measure == "converged":
        return _proven_postures(hand, result, pinch, reference, combos, int(n), rng)
    combos = [(f, s, np.flatnonzero(rm), np.flatnonzero(pm)) for f, s, rm, pm in combos if rm.any() and pm.any()]
    if not combos:
        raise ResultsError(None, f"nothing detected for {pinch} pinch"
                                 + (f" with {partner}" if partner else "") + " in these results")
    ref, ref_d = result.digits[reference], hand.digit(reference)
    ref_s = sample_digit(hand, ref_d, ref.grid, frames=[ref_d.distal, ref_d.tip])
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


def _combinations(result: PinchResult, pinch: str, reference: str, partners: list[str],
                  span_hl: float | None) -> list[tuple[str, int | None, np.ndarray, np.ndarray]]:
    """Per partner (and span with detections, or the one asked for) both digits' detections."""
    ref = result.digits[reference]
    out = []
    for finger in partners:
        part = result.digits[finger]
        if result.spans is not None and ref.by_span is not None and part.by_span is not None:
            spans = ([_pick_span(pinch, result.spans, part.by_span, span_hl, finger)] if span_hl is not None
                     else np.flatnonzero(part.by_span.any(axis=1)).tolist())
            for s in spans:
                ref_mask = ref.by_span[s] & ref.by_partner.get(finger, np.ones_like(ref.mask))
                out.append((finger, s, ref_mask, part.by_span[s]))
        else:
            out.append((finger, None, ref.by_partner.get(finger, ref.mask), part.mask))
    return out


def _proven_postures(hand, result, pinch, reference, combos, n, rng) -> list[Posture]:
    """The converged measure's postures: its stored proofs, spread over both fingertips."""
    ref_d, hl = hand.digit(reference), hand.hand_length
    found, where = {}, {}
    for c, (finger, s, ref_mask, part_mask) in enumerate(combos):
        pairs = proven_pairs(result, reference, finger, s, ref_mask, part_mask)
        if pairs.size:
            part_d = hand.digit(finger)
            frames = list(dict.fromkeys([part_d.distal, part_d.tip, *(part_d.points if pinch == "lateral" else ())]))
            found[c] = pairs
            where[c] = (frame_positions(hand, ref_d, pairs.ref_q, [ref_d.distal, ref_d.tip]),
                        frame_positions(hand, part_d, pairs.part_q, frames))
    if not found:
        raise ResultsError(None, f"no proven pair for {pinch} pinch in these results (the converged "
                                 "measure stores one per detection: were the results saved without partner_q?)")
    table = np.concatenate([np.column_stack([np.full(p.size, c), np.arange(p.size)]) for c, p in found.items()])
    if table.shape[0] > _MAX_PAIRS:
        table = table[np.sort(rng.choice(table.shape[0], _MAX_PAIRS, replace=False))]
    features = np.empty((table.shape[0], 6))
    for c in found:
        sel = table[:, 0] == c
        ref_pos, part_pos = where[c]
        tip = hand.digit(combos[c][0]).tip
        features[sel] = np.column_stack([ref_pos[ref_d.tip][table[sel, 1]], part_pos[tip][table[sel, 1]]])
    chosen = table[farthest_points(features / hl, n)]
    order = np.lexsort((np.arange(chosen.shape[0]), chosen[:, 0]))
    out = []
    for c, m in chosen[order]:
        finger, s = combos[c][0], combos[c][1]
        part_d, pairs, (ref_pos, part_pos) = hand.digit(finger), found[c], where[c]
        span = None if s is None or result.spans is None else float(result.spans[s])
        points = np.stack([part_pos[f][m] for f in part_d.points]) if pinch == "lateral" else None
        k = nearest_segment(ref_pos[ref_d.tip][m], points, span * hl) if points is not None and span is not None else -1
        t, j = int(pairs.ref_index[m]), int(pairs.part_index[m])
        out.append(_make_posture(hand, result, pinch, reference, finger, span, pairs.ref_q[m], pairs.part_q[m],
                                 (ref_pos[ref_d.distal][m], ref_pos[ref_d.tip][m]),
                                 (part_pos[part_d.distal][m], part_pos[part_d.tip][m]), points,
                                 None if t < 0 else t, None if j < 0 else j, k, "converged"))
    return out


def _posture(hand, result, pinch, reference, ref_s, finger, part_s, s, t, j, k) -> Posture:
    """A paper-measure posture: grid configurations ``t`` and ``j``, positions from the samples."""
    part_d = hand.digit(finger)
    points = np.stack([part_s.positions[f][j] for f in part_d.points]) if pinch == "lateral" else None
    span = None if s is None or result.spans is None else float(result.spans[s])
    return _make_posture(hand, result, pinch, reference, finger, span,
                         result.digits[reference].angles(t), result.digits[finger].angles(j),
                         (ref_s.distal[t], ref_s.tip[t]), (part_s.distal[j], part_s.tip[j]), points, t, j, k,
                         result.measure)


def _make_posture(hand, result, pinch, reference, finger, span, ref_q, part_q, ref_ends, part_ends, points,
                  t, j, k, measure) -> Posture:
    """A posture from both digits' joint values and positions (``points``: the partner's phalanx
    points, for lateral pinch; ``k``: the phalanx it touches, -1 for none)."""
    ref, part = result.digits[reference], result.digits[finger]
    q = configuration(hand, hand.digit(reference), ref_q)
    q = configuration(hand, hand.digit(finger), part_q, q)
    ref_phalanx = np.stack(ref_ends)
    if pinch == "lateral" and k >= 0 and points is not None:
        a, b = points[k], points[k + 1]
        ab = b - a
        u = float(np.clip(np.dot(ref_ends[1] - a, ab) / max(float(np.dot(ab, ab)), 1e-30), 0.0, 1.0))
        part_phalanx, contact = np.stack([a, b]), np.stack([ref_ends[1], a + u * ab])
    else:
        part_phalanx = np.stack(part_ends)
        contact = np.stack([ref_ends[1], part_ends[1]])
    return Posture(
        pinch, reference, finger, span, t, j, k if k >= 0 else None, q,
        dict(zip(ref.grid.joints, map(float, ref_q), strict=True)),
        dict(zip(part.grid.joints, map(float, part_q), strict=True)),
        ref_phalanx.copy(), part_phalanx.copy(), contact.copy(), measure,
    )
