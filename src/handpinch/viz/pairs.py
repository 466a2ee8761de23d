"""Example pinch postures (Fig. 14): one detected pair of configurations, both digits posed.

The results hold masks ("this configuration pinches with some partner configuration"), not the
pairs themselves. To pose both digits, the detected reference configurations (for the chosen
partner and span) are ordered from the most typical one (fingertip nearest the detected cloud's
centre) outwards, the first few hundred are kept, and the detectors' own pair searches
(:func:`handpinch.detect.alignment.aligned_pairs`, :func:`handpinch.detect.tip.tip_pairs`,
:func:`handpinch.detect.lateral.lateral_pairs`) are run on them against the detected partner
configurations, so a posture is a pair the detector itself accepts. For alignment the pair with
the closest fingertips wins; for lateral and tip pinch (where the span fixes the distance) the
most typical reference configuration that pinches, with its most central partner.

Results of the converged measure store the pair that proves each detection
(:mod:`handpinch.viz.proven`); their example is one of those, with no search run: for alignment
the proven pair with the closest fingertips, for lateral and tip pinch the most typical one
(both fingertips nearest the centre of the proven pairs').
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detect.alignment import aligned_pairs
from ..detect.geometry import norm3
from ..detect.lateral import lateral_pairs
from ..detect.tip import tip_pairs
from ..errors import NotFoundError, ResultsError
from ..hand import Digit, Hand
from ..kinematics import DigitSamples, configuration, frame_positions, sample_digit
from ..results import Evaluation, PinchResult
from .layers import span_key
from .proven import proven_pairs

# Reference configurations searched, most typical first, before giving up.
_MAX_TRIES = 400
# Lateral and tip pinch: the typical configurations are searched first, in batches this large
# at most, and the search stops at the first batch with a pair.
_BATCHES = (16, 64, _MAX_TRIES)
# Lateral pinch: pairs asked of the detector per index segment and batch.
_LATERAL_LIMIT = 64


@dataclass(frozen=True)
class PinchExample:
    """A detected pair: the reference digit and its partner posed together.

    Attributes
    ----------
    pinch : pinch type; reference, partner : the two digits.
    span_hl : span in hand lengths (lateral and tip pinch), else None.
    reference_index, partner_index : flat grid indices of the two configurations (paper
        measure); under the converged measure the sample index on the sampled side and None on
        the side whose configuration the search found.
    q : full Pinocchio configuration with both digits posed (others at ``hand.q0``).
    reference_tip_hand, partner_tip_hand : fingertip positions in the hand frame, (3,).
    """

    pinch: str
    reference: str
    partner: str
    span_hl: float | None
    reference_index: int | None
    partner_index: int | None
    q: np.ndarray
    reference_tip_hand: np.ndarray
    partner_tip_hand: np.ndarray
    measure: str = "paper"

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
    ResultsError
        Nothing was detected there.
    """
    result = evaluation.pinches.get(pinch)
    if result is None:
        raise NotFoundError("pinch type in the results", pinch, evaluation.pinches)
    if result.not_applicable or not result.digits:
        raise ResultsError(None, f"{pinch} pinch is not applicable to {evaluation.hand}: {result.not_applicable}")
    reference, finger = _pair_of_digits(result, pinch, finger)
    ref, part = result.digits[reference], result.digits[finger]
    span_index = None
    spans = result.spans
    if spans is not None and ref.by_span is not None and part.by_span is not None:
        span_index = _pick_span(result.pinch, spans, part.by_span, span_hl, finger)
        ref_mask = ref.by_span[span_index] & ref.by_partner.get(finger, np.ones_like(ref.mask))
        part_mask = part.by_span[span_index]
    else:
        ref_mask, part_mask = ref.by_partner.get(finger, ref.mask), part.mask
    where = f"{pinch} pinch of {reference} with {finger}" + (
        f" at span {spans[span_index]:g} HL" if spans is not None and span_index is not None else "")
    span = float(spans[span_index]) if spans is not None and span_index is not None else None
    if result.measure == "converged":
        return _proven_example(hand, result, pinch, reference, finger, span_index, span, ref_mask, part_mask,
                               where)
    ref_idx, part_idx = np.flatnonzero(ref_mask), np.flatnonzero(part_mask)
    if ref_idx.size == 0 or part_idx.size == 0:
        raise ResultsError(None, f"nothing detected for the {where} in these results")
    ref_d, part_d = hand.digit(reference), hand.digit(finger)
    ref_s = sample_digit(hand, ref_d, ref.grid, frames=[ref_d.distal, ref_d.tip])
    part_frames = [*part_d.points] if pinch == "lateral" else [part_d.distal, part_d.tip]
    part_s = sample_digit(hand, part_d, part.grid, frames=list(dict.fromkeys([*part_frames, part_d.tip])))
    tips = ref_s.tip[ref_idx]
    tries = ref_idx[np.argsort(norm3(tips - tips.mean(axis=0)), kind="stable")[:_MAX_TRIES]]
    best = _best_pair(pinch, result, ref_s, part_s, part_d, tries, part_idx, span, hand.hand_length)
    if best is None:
        raise ResultsError(None, f"no pair found for the {where} among {tries.size} "
                                 "detected reference configurations (were the results computed for this hand?)")
    t, j = best
    q = configuration(hand, ref_d, ref.angles(t))
    q = configuration(hand, part_d, part.angles(j), q)
    return PinchExample(pinch, reference, finger, span, t, j, q, ref_s.tip[t].copy(), part_s.tip[j].copy())


def _proven_example(hand: Hand, result: PinchResult, pinch: str, reference: str, finger: str,
                    span_index: int | None, span: float | None, ref_mask: np.ndarray, part_mask: np.ndarray,
                    where: str) -> PinchExample:
    """A converged result's example: one of its stored proofs, no search run."""
    if not (np.any(ref_mask) or np.any(part_mask)):
        raise ResultsError(None, f"nothing detected for the {where} in these results")
    pairs = proven_pairs(result, reference, finger, span_index, ref_mask, part_mask)
    if pairs.size == 0:
        raise ResultsError(None, f"no proven pair for the {where} in these results (the converged measure "
                                 "stores one per detection: were the results saved without partner_q?)")
    ref_d, part_d = hand.digit(reference), hand.digit(finger)
    ref_tips = frame_positions(hand, ref_d, pairs.ref_q, [ref_d.tip])[ref_d.tip]
    part_tips = frame_positions(hand, part_d, pairs.part_q, [part_d.tip])[part_d.tip]
    if pinch in ("alignment", "no_thumb"):  # parallel phalanges may be far apart: the closest pair
        m = int(np.argmin(norm3(part_tips - ref_tips)))
    else:  # the span fixes the distance: the most typical pair
        both = np.column_stack([ref_tips, part_tips])
        m = int(np.argmin(np.linalg.norm(both - both.mean(axis=0), axis=1)))
    q = configuration(hand, ref_d, pairs.ref_q[m])
    q = configuration(hand, part_d, pairs.part_q[m], q)
    t, j = int(pairs.ref_index[m]), int(pairs.part_index[m])
    return PinchExample(pinch, reference, finger, span, None if t < 0 else t, None if j < 0 else j, q,
                        ref_tips[m].copy(), part_tips[m].copy(), "converged")


def describe_pair(reference: str, ref_index: int | None, partner: str, part_index: int | None,
                  measure: str) -> str:
    """``thumb #12 with index #40`` (grid indices), or under the converged measure
    ``thumb sample #12 with index (solved)``: the sampled side and the side the search found."""
    def one(digit: str, index: int | None) -> str:
        if measure != "converged":
            return f"{digit} #{index}"
        return f"{digit} sample #{index}" if index is not None else f"{digit} (solved)"
    return f"{one(reference, ref_index)} with {one(partner, part_index)}"


def _pair_of_digits(result: PinchResult, pinch: str, finger: str | None) -> tuple[str, str]:
    """The reference digit of ``pinch`` and the partner asked for (or the first with detections)."""
    reference = "thumb" if pinch in ("lateral", "tip") else (
        getattr(result.settings, "reference", None) or next(iter(result.digits)))
    partners = [d for d in result.digits if d != reference]
    if finger is None:
        finger = next((d for d in partners if result.digits[d].detected), partners[0] if partners else "")
    if finger not in partners:
        raise NotFoundError(f"partner of {reference} in {pinch} pinch", finger, partners)
    return reference, finger


def _best_pair(pinch: str, result: PinchResult, ref_s: DigitSamples, part_s: DigitSamples, part_d: Digit,
               tries: np.ndarray, part_idx: np.ndarray, span: float | None,
               hl: float) -> tuple[int, int] | None:
    """The flat indices ``(reference, partner)`` of the pair to show, or None if none pinches."""
    best: tuple[int, int] | None = None
    if pinch in ("alignment", "no_thumb"):
        # Alignment only asks for parallel, overlapping distal phalanges, which may be far
        # apart; the pair whose fingertips are closest looks most like a pinch, so every try is
        # searched. Pairs come sorted by try, so ties go to the more typical configuration.
        pairs = _pairs(pinch, result, ref_s, part_s, part_d, tries, part_idx, span, hl)
        if pairs.shape[0]:
            t, j = tries[pairs[:, 0]], part_idx[pairs[:, 1]]
            k = int(np.argmin(norm3(part_s.tip[j] - ref_s.tip[t])))
            best = (int(t[k]), int(j[k]))
    else:
        # Lateral and tip pinch fix the distance by the span: the most typical reference
        # configuration that pinches will do, with the partner nearest the centre of its partners.
        for lo, hi in zip((0, *_BATCHES[:-1]), _BATCHES, strict=True):
            if lo >= tries.size:
                break
            pairs = _pairs(pinch, result, ref_s, part_s, part_d, tries[lo:hi], part_idx, span, hl)
            if pairs.shape[0]:
                first = pairs[pairs[:, 0] == pairs[:, 0].min(), 1]
                ctips = part_s.tip[part_idx[first]]
                k = int(np.argmin(norm3(ctips - ctips.mean(axis=0))))
                best = (int(tries[lo + pairs[:, 0].min()]), int(part_idx[first[k]]))
                break
    return best


def _pick_span(pinch: str, spans: np.ndarray, by_span: np.ndarray, span_hl: float | None, finger: str) -> int:
    counts = np.count_nonzero(by_span, axis=1)
    if span_hl is None:
        if not counts.any():
            raise ResultsError(None, f"nothing detected for {finger} in {pinch} pinch at any span")
        return int(np.argmax(counts))
    s = int(np.argmin(np.abs(spans - span_hl)))
    if abs(spans[s] - span_hl) > 1e-6 + 1e-3 * abs(span_hl):
        raise NotFoundError(f"span (HL) of {pinch} pinch", f"{span_hl:g}", [f"{v:g}" for v in spans])
    if counts[s] == 0:
        with_hits = [f"{v:g}" for v, c in zip(spans, counts, strict=True) if c]
        raise ResultsError(None, f"nothing detected for {finger} in {pinch} pinch at span "
                                 f"{span_hl:g} HL; spans with detections: {', '.join(with_hits) or 'none'}")
    return s


def _pairs(pinch, result, ref_s, part_s, part_d, tries, part_idx, span_hl, hl, *,
           segments: bool = False) -> np.ndarray:
    """Detected pairs of ``tries`` with ``part_idx``, by the detector's own pair search.

    Returns (K, 2) int rows of positions ``(in tries, in part_idx)``, without repeats, sorted;
    with ``segments``, (K, 3) rows whose last column is the index phalanx a lateral pair
    touches (-1 for the other pinch types). Tolerances and spans are given to the detectors in
    model units (hand lengths times ``hl``).
    """
    ref_distal, ref_tip = ref_s.distal[tries], ref_s.tip[tries]
    every = max(1, tries.size * part_idx.size)  # no cap: the search has found them all anyway
    if pinch in ("alignment", "no_thumb"):
        found = aligned_pairs(ref_distal, ref_tip, part_s.distal[part_idx], part_s.tip[part_idx],
                              eps=result.settings.eps, overlap=result.settings.overlap, limit=every)
        return _rows(found, segments)
    eps = result.settings.eps_hl * hl
    span = float(span_hl) * hl
    if pinch == "tip":
        found = tip_pairs(ref_distal, ref_tip, part_s.distal[part_idx], part_s.tip[part_idx],
                          span, eps, limit=every)
        return _rows(found, segments)
    points = np.stack([part_s.positions[f] for f in part_d.points], axis=1)[part_idx]
    samples = result.settings.samples
    per_segment = [lateral_pairs(ref_distal, ref_tip, points, span, k, eps, samples, limit=_LATERAL_LIMIT)
                   for k in range(points.shape[1] - 1)]
    if not segments:
        return np.unique(np.concatenate(per_segment).reshape(-1, 2), axis=0)
    tagged = [np.column_stack([np.asarray(f).reshape(-1, 2), np.full(np.asarray(f).size // 2, k)])
              for k, f in enumerate(per_segment)]
    return np.unique(np.concatenate(tagged).astype(np.int64), axis=0)


def _rows(found: np.ndarray, segments: bool) -> np.ndarray:
    pairs = np.unique(np.asarray(found).reshape(-1, 2), axis=0)
    return np.column_stack([pairs, np.full(pairs.shape[0], -1)]) if segments else pairs
