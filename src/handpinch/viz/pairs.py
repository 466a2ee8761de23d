"""Example pinch postures (Fig. 14): one detected pair of configurations, both digits posed.

The results hold masks ("this configuration pinches with some partner configuration"), not the
pairs themselves. To pose both digits, a reference configuration detected with the chosen
partner (and span) is taken, and the pinch condition is evaluated again for that single
reference configuration against every detected partner configuration: a few thousand tests, with
the detectors' own expressions from :mod:`handpinch.detect.geometry`. Reference configurations
are tried from the most typical one (fingertip nearest the detected cloud's centre) outwards,
up to a few hundred; for alignment the pair with the closest fingertips wins, for lateral and
tip pinch (where the span fixes the distance) the first pair found.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detect.geometry import dot3, norm3, sample_parameters, unit_directions
from ..errors import HandpinchError, NotFoundError
from ..hand import Hand
from ..kinematics import configuration, sample_digit
from ..results import DigitResult, Evaluation, PinchResult
from .layers import span_key

# Reference configurations tried before giving up; each try is one vectorised test.
_MAX_TRIES = 400


@dataclass(frozen=True)
class PinchExample:
    """A detected pair: the reference digit and its partner posed together.

    Attributes
    ----------
    pinch : pinch type; reference, partner : the two digits.
    span_hl : span in hand lengths (lateral and tip pinch), else None.
    reference_index, partner_index : flat grid indices of the two configurations.
    q : full Pinocchio configuration with both digits posed (others at ``hand.q0``).
    reference_tip_hand, partner_tip_hand : fingertip positions in the hand frame, (3,).
    """

    pinch: str
    reference: str
    partner: str
    span_hl: float | None
    reference_index: int
    partner_index: int
    q: np.ndarray
    reference_tip_hand: np.ndarray
    partner_tip_hand: np.ndarray

    @property
    def name(self) -> str:
        """Scene-path name, e.g. ``tip_index_span_0.2`` or ``alignment_middle``."""
        base = f"{self.pinch}_{self.partner}"
        return base if self.span_hl is None else f"{base}_{span_key(self.span_hl)}"


def pinch_example(
    hand: Hand,
    evaluation: Evaluation,
    pinch: str,
    finger: str | None = None,
    span_hl: float | None = None,
) -> PinchExample:
    """Find one detected pair of a pinch type, for a finger and (lateral, tip) a span.

    Parameters
    ----------
    pinch : ``alignment``, ``no_thumb``, ``lateral`` or ``tip``.
    finger : the partner digit (default: the first with detections); for lateral pinch the
        index finger.
    span_hl : span in hand lengths, matched to the nearest evaluated span (default: the span
        with the most detections for that finger).

    Raises
    ------
    NotFoundError
        The pinch, finger or span is not in the results (the message lists the valid ones).
    HandpinchError
        Nothing was detected there.
    """
    result = evaluation.pinches.get(pinch)
    if result is None:
        raise NotFoundError("pinch type in the results", pinch, evaluation.pinches)
    if result.not_applicable or not result.digits:
        raise HandpinchError(f"{pinch} pinch is not applicable to {evaluation.hand}: {result.not_applicable}")
    reference = "thumb" if pinch in ("lateral", "tip") else (
        result.settings.get("reference") or next(iter(result.digits)))
    partners = [d for d in result.digits if d != reference]
    if finger is None:
        finger = next((d for d in partners if result.digits[d].detected), partners[0] if partners else "")
    if finger not in partners:
        raise NotFoundError(f"partner of {reference} in {pinch} pinch", finger, partners)
    ref, part = result.digits[reference], result.digits[finger]
    ref_d, part_d = hand.digit(reference), hand.digit(finger)
    ref_s = sample_digit(hand, ref_d, ref.grid, frames=[ref_d.distal, ref_d.tip])
    part_frames = [*part_d.points] if pinch == "lateral" else [part_d.distal, part_d.tip]
    part_s = sample_digit(hand, part_d, part.grid, frames=list(dict.fromkeys([*part_frames, part_d.tip])))
    hl = hand.hand_length

    span_index = None
    if result.spans is not None and ref.by_span is not None and part.by_span is not None:
        span_index = _pick_span(result, part, span_hl, finger)
        ref_mask = ref.by_span[span_index] & ref.by_partner.get(finger, np.ones_like(ref.mask))
        part_mask = part.by_span[span_index]
    else:
        ref_mask, part_mask = ref.by_partner.get(finger, ref.mask), part.mask
    ref_idx, part_idx = np.flatnonzero(ref_mask), np.flatnonzero(part_mask)
    where = f"{pinch} pinch of {reference} with {finger}" + (
        f" at span {result.spans[span_index]:g} HL" if span_index is not None else "")
    if ref_idx.size == 0 or part_idx.size == 0:
        raise HandpinchError(f"nothing detected for the {where} in these results")

    if pinch in ("alignment", "no_thumb"):
        test = _alignment_test(ref_s, part_s, part_idx, result)
    elif pinch == "tip":
        test = _tip_test(ref_s, part_s, part_idx, result, float(result.spans[span_index]) * hl, hl)
    else:
        points = np.stack([part_s.positions[f] for f in part_d.points], axis=1)[part_idx]
        test = _lateral_test(ref_s, points, result, float(result.spans[span_index]) * hl, hl)

    tips = ref_s.tip[ref_idx]
    order = np.argsort(norm3(tips - tips.mean(axis=0)), kind="stable")
    # Alignment only asks for parallel, overlapping distal phalanges, which may be far apart;
    # the pair whose fingertips are closest looks most like a pinch, so every try is searched.
    # Lateral and tip pinch fix the distance by the span: the first pair found will do.
    closest = pinch in ("alignment", "no_thumb")
    best: tuple[float, int, int] | None = None
    for t in ref_idx[order[:_MAX_TRIES]]:
        hits = np.flatnonzero(test(int(t)))
        if hits.size == 0:
            continue
        cand = part_idx[hits]
        ctips = part_s.tip[cand]
        if closest:
            dist = norm3(ctips - ref_s.tip[int(t)])
        else:  # the partner configuration nearest the centre of those that pinch with t
            dist = norm3(ctips - ctips.mean(axis=0))
        k = int(np.argmin(dist))
        if best is None or (closest and dist[k] < best[0]):
            best = (float(dist[k]), int(t), int(cand[k]))
        if not closest:
            break
    if best is None:
        raise HandpinchError(f"no pair found for the {where} among {min(ref_idx.size, _MAX_TRIES)} "
                             "detected reference configurations (were the results computed for this hand?)")
    _, t, j = best
    q = configuration(hand, ref_d, ref.grid.angles(t))
    q = configuration(hand, part_d, part.grid.angles(j), q)
    span = float(result.spans[span_index]) if span_index is not None else None
    return PinchExample(pinch, reference, finger, span, t, j, q, ref_s.tip[t].copy(), part_s.tip[j].copy())


def _pick_span(result: PinchResult, part: DigitResult, span_hl: float | None, finger: str) -> int:
    counts = np.count_nonzero(part.by_span, axis=1)
    if span_hl is None:
        if not counts.any():
            raise HandpinchError(f"nothing detected for {finger} in {result.pinch} pinch at any span")
        return int(np.argmax(counts))
    s = int(np.argmin(np.abs(result.spans - span_hl)))
    if abs(result.spans[s] - span_hl) > 1e-6 + 1e-3 * abs(span_hl):
        raise NotFoundError(f"span (HL) of {result.pinch} pinch", f"{span_hl:g}",
                            [f"{v:g}" for v in result.spans])
    if counts[s] == 0:
        with_hits = [f"{v:g}" for v, c in zip(result.spans, counts, strict=True) if c]
        raise HandpinchError(f"nothing detected for {finger} in {result.pinch} pinch at span "
                             f"{span_hl:g} HL; spans with detections: {', '.join(with_hits) or 'none'}")
    return s


def _alignment_test(ref_s, part_s, part_idx, result):
    """Algorithm 1 for one reference configuration against the candidate partners."""
    eps = float(result.settings.get("eps", 1e-5))
    closed = result.settings.get("overlap", "open") == "closed"
    v_ref = unit_directions(ref_s.distal, ref_s.tip)
    jf, ef = part_s.distal[part_idx], part_s.tip[part_idx]
    v_f = unit_directions(jf, ef)

    def test(t: int) -> np.ndarray:
        vt = v_ref[t]
        a1, a2 = dot3(vt, ref_s.distal[t]), dot3(vt, ref_s.tip[t])
        b1, b2 = dot3(vt, jf), dot3(vt, ef)
        parallel = np.abs(1.0 - dot3(vt, v_f)) < eps
        overlap = np.minimum(max(a1, a2), np.maximum(b1, b2)) - np.maximum(min(a1, a2), np.minimum(b1, b2))
        return parallel & ((overlap >= 0) if closed else (overlap > 0))

    return test


def _tip_test(ref_s, part_s, part_idx, result, span: float, hl: float):
    """Algorithm 3 for one thumb configuration against the candidate finger configurations."""
    eps = float(result.settings.get("eps_hl", 1e-5)) * hl
    v_t = unit_directions(ref_s.distal, ref_s.tip)
    f_tip = part_s.tip[part_idx]
    v_f = unit_directions(part_s.distal[part_idx], f_tip)

    def test(t: int) -> np.ndarray:
        p_et = ref_s.tip[t]
        d_f = norm3(p_et - f_tip)
        posture = (1.0 - np.abs(dot3(v_t[t], v_f)) > 0) & (p_et[1] >= f_tip[:, 1]) & (f_tip[:, 2] >= p_et[2])
        return posture & (np.abs(d_f - span) < eps)

    return test


def _lateral_test(ref_s, index_points, result, span: float, hl: float):
    """Algorithm 2 for one thumb configuration against the candidate index configurations.

    ``index_points`` is (M, P, 3): the phalanx points of the candidates, root to tip.
    """
    eps = float(result.settings.get("eps_hl", 1e-5)) * hl
    s = sample_parameters(int(result.settings.get("samples", 11)))
    a, b = index_points[:, :-1], index_points[:, 1:]
    p_lai = a[:, :, None, :] + s[None, None, :, None] * (b - a)[:, :, None, :]  # (M, K, s, 3)
    x_lo = np.minimum(a[..., 0], b[..., 0])
    x_hi = np.maximum(a[..., 0], b[..., 0])

    def test(t: int) -> np.ndarray:
        p_jt, p_et = ref_s.distal[t], ref_s.tip[t]
        hit = np.zeros(index_points.shape[0], dtype=bool)
        for q in p_jt + s[:, None] * (p_et - p_jt):
            dist = norm3(q - p_lai)
            posture = (q[1] >= p_lai[..., 1]) & ((x_lo <= q[0]) & (q[0] <= x_hi))[..., None]
            hit |= ((np.abs(dist - span) < eps) & posture).any(axis=(1, 2))
        return hit

    return test
