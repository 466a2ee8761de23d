"""Results of the converged measure: bounds, replicate standard errors, JSON and .npz round trip.

The evaluations here are built by hand with made-up masks: they test the containers and the
file format, not the searches that fill them.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from handpinch.errors import NotFoundError, ResultsError
from handpinch.grid import JointGrid
from handpinch.results import DigitResult, Evaluation, PinchResult, replicate_stderr
from handpinch.results_io import NOT_RESULTS, load_results, save_results
from handpinch.settings import Settings
from test_results import _meta, _rewrite, assert_same

N, R = 320, 16


def _sobol_like(digit, rng, n=N):
    """Uniform samples of the digit's box, split into R replicates (stands in for Sobol')."""
    lower, upper = np.asarray(digit.lower), np.asarray(digit.upper)
    return lower + rng.random((n, len(lower))) * (upper - lower), np.repeat(np.arange(R, dtype=np.int16), n // R)


def _digit(hand, name, partners, rng, *, spans=0, segments=0, k_partner=3):
    d = hand.digit(name)
    samples, replicate = _sobol_like(d, rng)
    mask = rng.random(N) < 0.3
    possible = mask | (rng.random(N) < 0.2)
    by_span = by_segment = pbs = pbseg = None
    if spans:
        by_span = (rng.random((spans, N)) < 0.1) & mask
        by_span[0] |= mask & ~by_span.any(axis=0)  # the union over spans is the mask
        pbs = by_span | (rng.random((spans, N)) < 0.1) & possible
    if segments:
        by_segment = np.stack([mask & (rng.random(N) < 0.5) for _ in range(segments)])
        pbseg = by_segment | (rng.random((segments, N)) < 0.1)
    shape = (spans, N, k_partner) if spans else (N, k_partner)
    q = {p: np.where((mask if not spans else by_span)[..., None], rng.random(shape), np.nan) for p in partners}
    return DigitResult(name, JointGrid.for_digit(d, "res1"), mask, N, {p: mask for p in partners},
                       by_span=by_span, by_segment=by_segment, samples=samples, replicate=replicate,
                       possible=possible, possible_by_span=pbs, possible_by_segment=pbseg, partner_q=q)


@pytest.fixture(scope="module")
def converged(case1):
    rng = np.random.default_rng(7)
    settings = Settings(measure="converged", samples=N, seed=3)
    spans = np.asarray(settings.tip.spans_hl)
    alignment = PinchResult("alignment", settings.for_pinch("alignment"), {
        "thumb": _digit(case1, "thumb", ("index", "middle"), rng),
        "index": _digit(case1, "index", ("thumb",), rng, k_partner=4),
    }, measure="converged")
    tip = PinchResult("tip", settings.for_pinch("tip"), {
        "thumb": _digit(case1, "thumb", ("index",), rng, spans=spans.size),
        "index": _digit(case1, "index", ("thumb",), rng, spans=spans.size, k_partner=4),
    }, spans=spans, measure="converged")
    lateral = PinchResult("lateral", settings.for_pinch("lateral"), {
        "thumb": _digit(case1, "thumb", ("index",), rng, spans=len(settings.lateral.spans_hl), segments=3),
    }, spans=np.asarray(settings.lateral.spans_hl), measure="converged")
    info = {"hand_length": case1.hand_length, "handedness": case1.handedness, "mirrored": case1.mirrored,
            "digits": {n: {"joints": list(d.joints), "samples": N} for n, d in case1.digits.items()}}
    return Evaluation(case1.name, info, settings, {"alignment": alignment, "tip": tip, "lateral": lateral},
                      {"total": 1.5})


def _strict_json(text):
    def refuse(name):
        raise AssertionError(f"{name} in JSON")
    return json.loads(text, parse_constant=refuse)


# --------------------------------------------------------------------------- standard error


def test_replicate_stderr_is_the_spread_of_the_replicates():
    rng = np.random.default_rng(0)
    rep = rng.permutation(np.repeat(np.arange(8), 50))  # replicates need not be contiguous
    mask = rng.random((3, rep.size)) < 0.4
    by_hand = [np.std([mask[s][rep == r].mean() for r in range(8)], ddof=1) / math.sqrt(8) for s in range(3)]
    assert replicate_stderr(mask, rep) == pytest.approx(by_hand, rel=1e-12)
    assert replicate_stderr(mask, rep).shape == (3,)
    one = replicate_stderr(mask[1], rep)
    assert isinstance(one, float) and one == pytest.approx(by_hand[1], rel=1e-12)


def test_replicate_stderr_without_replicates_is_nan():
    mask = np.ones(10, dtype=bool)
    assert math.isnan(replicate_stderr(mask, None))
    assert math.isnan(replicate_stderr(mask, np.zeros(10, dtype=np.int16)))  # one replicate: no spread
    assert np.isnan(replicate_stderr(np.ones((2, 10), dtype=bool), None)).all()
    # Every replicate the same ratio: no spread at all.
    assert replicate_stderr(np.tile([True, False], 8), np.repeat(np.arange(4), 4)) == 0.0


# --------------------------------------------------------------------------- DigitResult


def test_bounds_and_properties(converged):
    r = converged.pinches["alignment"].digits["thumb"]
    assert r.ratio_low == r.ratio == r.mask.mean()
    assert r.ratio_high == r.possible.mean() >= r.ratio_low
    assert r.stderr == replicate_stderr(r.mask, r.replicate) > 0
    assert np.array_equal(r.angles(5), r.samples[5]) and np.array_equal(r.angles([1, 2]), r.samples[[1, 2]])


def test_a_paper_result_has_no_bounds(case1):
    grid = JointGrid.for_digit(case1.digit("index"), "res1")
    mask = np.zeros(grid.size, dtype=bool)
    mask[::3] = True
    r = DigitResult("index", grid, mask, grid.size)
    assert r.ratio_high == r.ratio_low == r.ratio and math.isnan(r.stderr)
    assert np.array_equal(r.angles(4), grid.angles(4))
    assert set(r.tally()) == {"evaluated", "detected", "ratio"}


def test_tally_of_a_converged_digit(converged):
    r = converged.pinches["tip"].digits["thumb"]
    t = r.tally()
    assert t["ratio_low"] == t["ratio"] <= t["ratio_high"] and t["stderr"] == r.stderr
    assert t["sample_set"] == "sobol"
    assert t["by_span_possible"] == [int(c) for c in r.possible_by_span.sum(axis=1)]
    assert all(p >= d for p, d in zip(t["by_span_possible"], t["by_span"], strict=True))
    assert t["by_span_stderr"] == pytest.approx(list(replicate_stderr(r.by_span, r.replicate)), nan_ok=True)
    plain = converged.pinches["alignment"].digits["thumb"].tally()
    assert "by_span_possible" not in plain and "by_span_stderr" not in plain


def test_a_converged_digit_on_its_grid(case1):
    """The digit's own grid as the sample set: bounds, no replicates, no standard error."""
    grid = JointGrid.for_digit(case1.digit("index"), "res1")
    mask = np.arange(grid.size) % 4 == 0
    r = DigitResult("index", grid, mask, grid.size, possible=np.arange(grid.size) % 2 == 0)
    t = r.tally()
    assert t["sample_set"] == "grid" and math.isnan(t["stderr"]) and t["ratio_high"] == r.possible.mean()
    assert r.ratio_low == mask.mean() < r.ratio_high


def test_pinch_result_measure():
    with pytest.raises(NotFoundError, match="measure"):
        PinchResult("tip", Settings().for_pinch("tip"), {}, measure="exact")
    assert PinchResult("tip", Settings().for_pinch("tip"), {}).measure == "paper"


# --------------------------------------------------------------------------- JSON


def test_json_of_the_converged_measure(converged):
    d = _strict_json(converged.to_json())
    assert d["measure"] == {**Settings(measure="converged", samples=N, seed=3).measure.to_dict(), "ratio_is": "lower"}
    assert d["measure"]["kind"] == "converged" and d["measure"]["samples"] == N
    assert Settings.from_dict(d["settings"]) == converged.settings
    for pinch, digits in d["results"].items():
        for name, t in digits.items():
            assert t["ratio_low"] <= t["ratio"] <= t["ratio_high"], (pinch, name)
            assert t["stderr"] >= 0 and t["sample_set"] == "sobol"


def test_json_has_no_nan_where_a_standard_error_is_undefined(case1):
    grid = JointGrid.for_digit(case1.digit("thumb"), "res1")
    mask = np.zeros(grid.size, dtype=bool)
    r = DigitResult("thumb", grid, mask, grid.size, possible=mask, by_span=np.zeros((2, grid.size), bool))
    ev = Evaluation("h", {}, Settings(measure="converged"),
                    {"tip": PinchResult("tip", Settings().for_pinch("tip"), {"thumb": r}, measure="converged")})
    t = _strict_json(ev.to_json())["results"]["tip"]["thumb"]
    assert t["stderr"] is None and t["by_span_stderr"] == [None, None]


def test_json_of_the_papers_measure_only_gains_the_measure(coarse_paper):
    d = coarse_paper.to_dict()
    assert d["measure"] == {"kind": "paper"}
    assert d["settings"] == Settings(step_deg=45).to_dict()
    for digits in d["results"].values():
        for t in digits.values():
            assert not {"ratio_low", "ratio_high", "stderr", "sample_set"} & set(t)


@pytest.fixture(scope="module")
def coarse_paper(case1):
    from handpinch.evaluate import evaluate

    return evaluate(case1, step_deg=45, pinches=("alignment", "tip"))


# --------------------------------------------------------------------------- .npz


def test_round_trip_of_a_converged_evaluation(converged, tmp_path):
    path = save_results(converged, tmp_path / "c.npz")
    assert _meta(path)["pinches"]["tip"]["measure"] == "converged"
    with np.load(path, allow_pickle=False) as npz:
        names = set(npz.files)
        assert npz["tip/thumb/replicate"].dtype == np.int16
        assert {npz[k].dtype.kind for k in npz.files} <= {"u", "f", "i", "U"}
    for key in ("samples", "replicate", "possible", "possible_by_span", "partner_q/index"):
        assert f"tip/thumb/{key}" in names
    assert "lateral/thumb/possible_by_segment" in names
    back = load_results(path)
    assert_same(converged, back)
    assert back.to_dict() == converged.to_dict()
    assert back.pinches["tip"].digits["index"].partner_q["thumb"].shape == (len(converged.pinches["tip"].spans), N, 4)


def test_malformed_converged_arrays_are_named(converged, tmp_path):
    good = save_results(converged, tmp_path / "good.npz")
    meta = _meta(good)
    bad_measure = json.loads(json.dumps(meta))
    bad_measure["pinches"]["tip"]["measure"] = "exact"
    cases = {
        "samples of wrong width": ({"tip__thumb__samples": np.zeros((N, 2))}, "'tip/thumb/samples' must be float"),
        "replicate as floats": ({"tip__thumb__replicate": np.zeros(N)}, "'tip/thumb/replicate' must be integer"),
        "possible of wrong length": ({"tip__thumb__possible": np.zeros(N + 1, bool)}, "'tip/thumb/possible'"),
        "partner_q of wrong shape": ({"alignment__thumb__partner_q__index": np.zeros((N - 1, 3))},
                                     "'alignment/thumb/partner_q/index' must be float"),
        "partner_q missing": ("drop:alignment/thumb/partner_q/index", "missing array 'alignment/thumb/partner_q/index'"),
        "unknown measure": (bad_measure, "'meta.pinches.tip.measure' must be one of paper, converged"),
    }
    for k, (name, (spec, detail)) in enumerate(cases.items()):
        if isinstance(spec, str):
            path = _rewrite(good, tmp_path / f"{k}.npz", drop=(spec[5:],))
        elif "format" in spec:
            path = _rewrite(good, tmp_path / f"{k}.npz", meta=spec)
        else:
            path = _rewrite(good, tmp_path / f"{k}.npz", **spec)
        with pytest.raises(ResultsError) as info:
            load_results(path)
        message = str(info.value)
        assert message.startswith(f"{path}: {NOT_RESULTS}") and detail in message, (name, message)


# --------------------------------------------------------------------------- check_hand


def test_check_hand_reads_the_samples(converged, case1):
    converged.check_hand(case1)  # every sample inside the hand's ranges
    tip = converged.pinches["tip"]
    r = tip.digits["index"]
    outside = r.samples.copy()
    outside[3, 1] = case1.digit("index").upper[1] + 1e-6
    moved = PinchResult("tip", tip.settings, {"index": DigitResult(
        r.digit, r.grid, r.mask, r.evaluated, samples=outside, replicate=r.replicate, possible=r.possible)},
        spans=tip.spans, measure="converged")
    ev = Evaluation(converged.hand, converged.hand_info, converged.settings, {"tip": moved})
    with pytest.raises(ResultsError, match=r"tip samples of joint '.*' \(index\) spans .* outside the hand's range"):
        ev.check_hand(case1)
    inside = outside.copy()
    inside[3, 1] = case1.digit("index").upper[1] + 1e-10  # within the tolerance
    Evaluation(converged.hand, converged.hand_info, converged.settings, {"tip": PinchResult(
        "tip", tip.settings, {"index": DigitResult(r.digit, r.grid, r.mask, r.evaluated, samples=inside)},
        spans=tip.spans, measure="converged")}).check_hand(case1)
