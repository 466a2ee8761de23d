"""Fixtures of the viewer's tests: case 4 and its results on coarse grids, by the reference loops."""

from __future__ import annotations

import numpy as np
import pytest
from viz_coarse import EPS, LATERAL_SAMPLES, LATERAL_SPANS, STEP_DEG, TIP_SPANS

from handpinch import JointGrid
from handpinch.kinematics import sample_digit
from handpinch.results import DigitResult, Evaluation, PinchResult
from reference.alignment import detect_alignment_reference
from reference.lateral import detect_lateral_reference
from reference.tip import detect_tip_reference


@pytest.fixture(scope="session")
def hand(case4):
    return case4


@pytest.fixture(scope="session")
def evaluation(hand):
    """Alignment, tip and lateral results on coarse grids, computed by the reference loops."""
    grids = {n: JointGrid.for_digit(d, step_deg=STEP_DEG) for n, d in hand.digits.items()}
    s = {n: sample_digit(hand, n, g) for n, g in grids.items()}
    fingers = list(hand.fingers)
    pinches = {}
    al = detect_alignment_reference(s["thumb"].distal, s["thumb"].tip,
                                    {f: (s[f].distal, s[f].tip) for f in fingers}, eps=EPS["alignment"])
    digits = {"thumb": DigitResult("thumb", grids["thumb"], al.reference_mask, grids["thumb"].size,
                                   dict(al.reference_masks))}
    for f in fingers:
        digits[f] = DigitResult(f, grids[f], al.partner_masks[f], grids[f].size, {"thumb": al.partner_masks[f]})
    pinches["alignment"] = PinchResult("alignment", {"eps": EPS["alignment"], "overlap": "open"}, digits)

    tip = detect_tip_reference(s["thumb"].distal, s["thumb"].tip, {f: (s[f].distal, s[f].tip) for f in fingers},
                               spans=TIP_SPANS, eps=EPS["tip"])
    thumb_by_span = np.logical_or.reduce([tip.thumb[f] for f in fingers])
    digits = {"thumb": DigitResult("thumb", grids["thumb"], thumb_by_span.any(axis=0), grids["thumb"].size,
                                   {f: tip.thumb[f].any(axis=0) for f in fingers}, by_span=thumb_by_span)}
    for f in fingers:
        digits[f] = DigitResult(f, grids[f], tip.finger[f].any(axis=0), grids[f].size,
                                {"thumb": tip.finger[f].any(axis=0)}, by_span=tip.finger[f])
    pinches["tip"] = PinchResult("tip", {"eps_hl": EPS["tip"]}, digits, spans=TIP_SPANS)

    lat = detect_lateral_reference(s["thumb"].distal, s["thumb"].tip, s["index"].phalanx_points(),
                                   spans=LATERAL_SPANS, eps=EPS["lateral"], samples=LATERAL_SAMPLES)
    th, ix = lat.thumb, lat.index
    digits = {
        "thumb": DigitResult("thumb", grids["thumb"], th.any(axis=(0, 1)), grids["thumb"].size,
                             by_span=th.any(axis=1), by_segment=th.any(axis=0)),
        "index": DigitResult("index", grids["index"], ix.any(axis=(0, 1)), grids["index"].size,
                             by_span=ix.any(axis=1), by_segment=ix.any(axis=0)),
    }
    pinches["lateral"] = PinchResult("lateral", {"eps_hl": EPS["lateral"], "samples": LATERAL_SAMPLES},
                                     digits, spans=LATERAL_SPANS)
    info = {"digits": {n: {"joints": list(g.joints), "samples": g.size} for n, g in grids.items()}}
    return Evaluation(hand.name, info, {"resolution": None, "step_deg": STEP_DEG}, pinches)


