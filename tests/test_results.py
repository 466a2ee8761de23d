"""Results files: the .npz codec round trip, files of formats 1 and 2 still read, bad files refused."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from handpinch import paper
from handpinch.errors import HandpinchError, ResultsError
from handpinch.evaluate import evaluate
from handpinch.load import build_hand
from handpinch.results import FORMAT, Evaluation
from handpinch.results_io import NOT_RESULTS, READERS, load_results, save_results
from handpinch.settings import Settings, TipSettings
from handpinch.spec import HandSpec, spec_from_names

DATA = Path(__file__).parent / "data"
#: The files of format 1 and the options they were evaluated with (tests/data).
FORMAT1 = {
    "results_format1": ("case1", {"step_deg": 45}, None),
    "results_format1_ranges": ("case2", {"step_deg": 60, "overlap": "closed", "tip_ranges": paper.TIP_FINGER_RANGE},
                               ("alignment", "tip")),
}


@pytest.fixture(scope="module")
def coarse(case1):
    return evaluate(case1, step_deg=45)


def _meta(path):
    with np.load(path, allow_pickle=False) as npz:
        return json.loads(str(npz["meta"]))


def _rewrite(src, dst, *, meta=None, drop=(), **replace):
    """Copy a results file, replacing its meta (a JSON text or dict) or arrays, or dropping arrays."""
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k not in drop}
    if meta is not None:
        arrays["meta"] = np.array(meta if isinstance(meta, str) else json.dumps(meta))
    arrays.update({k.replace("__", "/"): v for k, v in replace.items()})
    np.savez(dst, **arrays)
    return dst


def assert_same(a: Evaluation, b: Evaluation, *, seconds: bool = True, added: tuple[str, ...] = ()) -> None:
    """Everything an Evaluation holds, compared field by field (arrays exactly); ``added`` names
    hand_info keys that ``b`` records and ``a``, written by an older version, does not."""
    assert a.hand == b.hand and a.settings == b.settings
    assert a.hand_info == {k: v for k, v in b.hand_info.items() if k not in added}
    assert list(a.pinches) == list(b.pinches)
    for name, p in a.pinches.items():
        q = b.pinches[name]
        assert type(p.settings) is type(q.settings) and p.settings == q.settings, name
        assert p.not_applicable == q.not_applicable and p.measure == q.measure
        assert (p.spans is None) == (q.spans is None)
        if p.spans is not None:
            assert np.array_equal(p.spans, q.spans)
        if seconds:
            assert p.seconds == q.seconds
        assert list(p.digits) == list(q.digits)
        for d, r in p.digits.items():
            s = q.digits[d]
            assert r.evaluated == s.evaluated and r.grid.joints == s.grid.joints
            assert all(np.array_equal(u, v) for u, v in zip(r.grid.values, s.grid.values, strict=True))
            assert r.mask.dtype == s.mask.dtype == bool and np.array_equal(r.mask, s.mask), (name, d)
            assert list(r.by_partner) == list(s.by_partner)
            assert all(np.array_equal(r.by_partner[k], s.by_partner[k]) for k in r.by_partner)
            for attr in ("by_span", "by_segment", "samples", "replicate", "possible", "possible_by_span",
                         "possible_by_segment"):
                u, v = getattr(r, attr), getattr(s, attr)
                assert (u is None) == (v is None) and (u is None or np.array_equal(u, v)), (name, d, attr)
                assert u is None or u.dtype == v.dtype, (name, d, attr)
            assert list(r.partner_q) == list(s.partner_q)
            assert all(np.array_equal(r.partner_q[k], s.partner_q[k], equal_nan=True) for k in r.partner_q)


# --------------------------------------------------------------------------- round trip


def test_round_trip_keeps_everything(coarse, tmp_path):
    path = save_results(coarse, tmp_path / "sub" / "r.npz")
    back = load_results(path)
    assert_same(coarse, back)
    assert back.timing_s == coarse.timing_s and back.source == path
    assert back.to_dict() == coarse.to_dict()
    assert _meta(path)["format"] == FORMAT == "handpinch-evaluation-4"


def test_round_trip_of_options_and_not_applicable_pinches(case1, tmp_path):
    spec = spec_from_names(case1.model)
    no_thumb = build_hand(case1.model, HandSpec(digits={d: s for d, s in spec.digits.items() if d != "thumb"},
                                                hand_length=1.0))
    ev = evaluate(no_thumb, step_deg=60, eps=1e-3, overlap="closed", lateral_samples=4, tip_spans=[0.25, 0.5])
    assert ev.pinches["tip"].not_applicable and ev.pinches["lateral"].not_applicable
    back = load_results(save_results(ev, tmp_path / "r.npz"))
    assert_same(ev, back)
    assert back.pinches["lateral"].settings.samples == 4
    assert back.pinches["tip"].settings.spans_hl == (0.25, 0.5)
    assert back.pinches["no_thumb"].settings.reference == paper.NO_THUMB_REFERENCE


def test_files_are_plain_arrays(coarse, tmp_path):
    path = save_results(coarse, tmp_path / "r.npz")
    with np.load(path, allow_pickle=False) as npz:
        kinds = {npz[k].dtype.kind for k in npz.files}
        mask = npz["alignment/thumb/mask"]
        grid = [npz[k] for k in sorted(npz.files) if k.startswith("alignment/thumb/grid/")]
    assert kinds <= {"u", "f", "U"}  # bit-packed masks, float grids and spans, the JSON meta
    # A mask is its bits, eight configurations a byte, the first in the high bit.
    n = int(np.prod([g.size for g in grid]))
    assert mask.dtype == np.uint8 and mask.shape == ((n + 7) // 8,)
    np.testing.assert_array_equal(np.unpackbits(mask, count=n).view(bool), coarse.pinches["alignment"].digits["thumb"].mask)


# --------------------------------------------------------------------------- format 1


@pytest.mark.parametrize("stem", sorted(FORMAT1))
def test_format1_files_load_and_match_a_fresh_evaluation(paper_hands, stem):
    case, options, pinches = FORMAT1[stem]
    old = load_results(DATA / f"{stem}.npz")
    assert _meta(DATA / f"{stem}.npz")["format"] == "handpinch-evaluation-1"
    fresh = evaluate(paper_hands[case], pinches=pinches or ("alignment", "no_thumb", "lateral", "tip"), **options)
    # Format-1 files predate the handedness record (every hand was evaluated unmirrored).
    assert_same(old, fresh, seconds=False, added=("handedness", "mirrored"))
    assert fresh.hand_info["mirrored"] is False
    # The JSON written alongside, by the same version, gives the same counts and ratios.
    written = json.loads((DATA / f"{stem}.json").read_text())
    now = old.to_dict()
    # What format 3 added: the measure, said once at the top (the paper's for every older file),
    # and each paper-measure pinch's sampling check (older files have none).
    assert set(now) == set(written) | {"measure", "sampling"} and now["measure"] == {"kind": "paper"}
    assert now["sampling"] == {}
    assert now["format"] == FORMAT and written["format"] == "handpinch-evaluation-1"
    assert now["results"] == written["results"]
    assert now["settings"] == {**written["settings"], "measure": Settings().measure.to_dict()}
    assert now["hand"] == written["hand"] and now["spans_hl"] == written["spans_hl"]


def test_format1_settings_become_typed(paper_hands):
    old = load_results(DATA / "results_format1_ranges.npz")
    tip = old.pinches["tip"].settings
    assert isinstance(tip, TipSettings) and tip.finger_ranges == paper.TIP_FINGER_RANGE
    assert tip.full_denominator is True and tip.spans_hl == paper.TIP.spans_hl
    assert old.pinches["alignment"].settings.overlap == "closed"
    assert old.settings.grid.resolution is None and old.settings.grid.step_deg == 60.0
    # Written again, it is a file of the current format holding the same.
    assert old.to_dict()["format"] == FORMAT


def test_format1_file_saved_again_reads_as_the_current_format(tmp_path):
    old = load_results(DATA / "results_format1.npz")
    path = save_results(old, tmp_path / "again.npz")
    assert _meta(path)["format"] == FORMAT
    assert_same(old, load_results(path))


# --------------------------------------------------------------------------- format 2


def test_format2_file_loads_and_matches_a_fresh_evaluation(case1):
    path = DATA / "results_format2.npz"
    assert _meta(path)["format"] == "handpinch-evaluation-2"
    old = load_results(path)
    fresh = evaluate(case1, pinches=("alignment", "tip"), resolution="res1")
    assert_same(old, fresh, seconds=False)
    assert all(p.measure == "paper" for p in old.pinches.values())
    assert old.to_dict()["results"] == fresh.to_dict()["results"]


# --------------------------------------------------------------------------- format 3


def test_format3_file_loads_and_matches_a_fresh_evaluation(case1):
    path = DATA / "results_format3.npz"
    assert _meta(path)["format"] == "handpinch-evaluation-3"
    with np.load(path, allow_pickle=False) as npz:
        assert npz["alignment/thumb/mask"].dtype == bool  # stored unpacked
    old = load_results(path)
    # The file records the sample-set default of its time (None, the grid), unread by the paper measure.
    fresh = evaluate(case1, pinches=("alignment", "tip"), resolution="res1", measure="paper", samples=None)
    assert_same(old, fresh, seconds=False)
    assert old.to_dict()["results"] == fresh.to_dict()["results"]


def test_format3_converged_file_loads_and_saves_again_the_same(tmp_path):
    path = DATA / "results_format3_converged.npz"
    assert _meta(path)["format"] == "handpinch-evaluation-3"
    old = load_results(path)
    assert all(p.measure == "converged" for p in old.pinches.values())
    tip = old.pinches["tip"].digits["thumb"]
    assert tip.possible_by_span is not None and tip.possible_by_span.dtype == bool
    assert np.all(tip.possible_by_span >= tip.by_span)
    again = load_results(save_results(old, tmp_path / "again.npz"))
    assert _meta(tmp_path / "again.npz")["format"] == FORMAT
    assert_same(old, again)


def test_every_reader_is_tested():
    assert set(READERS) == {"handpinch-evaluation-1", "handpinch-evaluation-2", "handpinch-evaluation-3", FORMAT}


# --------------------------------------------------------------------------- bad files


def test_unknown_format_names_the_version(coarse, tmp_path):
    good = save_results(coarse, tmp_path / "good.npz")
    for fmt in ("handpinch-evaluation-99", 2, None):
        path = _rewrite(good, tmp_path / "v.npz", meta={**_meta(good), "format": fmt})
        with pytest.raises(ResultsError) as info:
            load_results(path)
        message = str(info.value)
        assert message.startswith(f"{path}: results format {fmt!r} is not one this handpinch reads"), message
        assert "handpinch-evaluation-1, handpinch-evaluation-2, handpinch-evaluation-3" in message
        assert info.value.path == str(path)


def test_malformed_files_name_what_is_wrong(coarse, tmp_path):
    good = save_results(coarse, tmp_path / "good.npz")
    meta = _meta(good)
    n = coarse.pinches["alignment"].digits["index"].grid.size

    def changed(edit):
        m = json.loads(json.dumps(meta))
        edit(m)
        return m

    text = tmp_path / "text.npz"
    text.write_text("a,b\n1,2\n")
    npy = tmp_path / "bare.npz"
    with npy.open("wb") as f:
        np.save(f, np.zeros(3))
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    cases = {
        "text file": (text, ""),
        "bare .npy": (npy, ""),
        "truncated archive": (cut, ""),
        "meta a JSON list": ("[1, 2]", "'meta' must be dict"),
        "meta not JSON": ("{oops", "'meta' is not valid JSON"),
        "no format": (changed(lambda m: m.pop("format")), "'meta.format' is missing"),
        "meta without pinches": (changed(lambda m: m.pop("pinches")), "'meta.pinches' is missing"),
        "digit without joints": (changed(lambda m: m["pinches"]["alignment"]["digits"]["index"].pop("joints")),
                                 "'meta.pinches.alignment.digits.index.joints' is missing"),
        "bad settings": (changed(lambda m: m["settings"].update(eps=-1)),
                         "'meta.settings': alignment.eps: must be a positive finite number, got -1"),
        "unknown setting": (changed(lambda m: m["settings"]["lateral"].update(colour="red")),
                            "'meta.settings': lateral.colour: unknown setting"),
        "bad pinch settings": (changed(lambda m: m["pinches"]["tip"]["settings"].update(spans_hl=[])),
                               "'meta.pinches.tip.settings': tip.spans_hl: must name at least one span"),
        "unknown pinch": (changed(lambda m: m["pinches"].update(pulp=m["pinches"]["tip"])),
                          "unknown pinch type 'pulp' in 'meta.pinches'"),
        "no meta": ("drop:meta", "no 'meta' entry"),
        "missing mask": ("drop:alignment/index/mask", "missing array 'alignment/index/mask'"),
        "mask not packed": ({"alignment__index__mask": np.zeros(n)},
                            f"array 'alignment/index/mask' must be bit-packed uint8 ({n} bits per row) "
                            f"of shape ({(n + 7) // 8},)"),
        "mask of the wrong length": ({"alignment__index__mask": np.zeros((n + 7) // 8 + 1, dtype=np.uint8)},
                                     f"must be bit-packed uint8 ({n} bits per row)"),
        "grid of text": ({"alignment__index__grid__0": np.array(["a"])},
                         "array 'alignment/index/grid/0' must be a 1-D float array"),
        "spans of ints": ({"tip__spans": np.arange(13)}, "array 'tip/spans' must be a 1-D float array"),
        "object array": ({"alignment__index__mask": np.array([None, 1])}, ""),
    }
    for k, (case, (spec, detail)) in enumerate(cases.items()):
        if isinstance(spec, Path):
            path = spec
        elif isinstance(spec, str) and spec.startswith("drop:"):
            path = _rewrite(good, tmp_path / f"{k}.npz", drop=(spec[5:],))
        elif isinstance(spec, dict) and "format" not in spec and "hand" not in spec:
            path = _rewrite(good, tmp_path / f"{k}.npz", **spec)
        else:
            path = _rewrite(good, tmp_path / f"{k}.npz", meta=spec)
        with pytest.raises(ResultsError) as info:
            load_results(path)
        message = str(info.value)
        assert isinstance(info.value, HandpinchError) and info.value.path == str(path), case
        assert message.startswith(f"{path}: {NOT_RESULTS}"), (case, message)
        assert detail in message, (case, message)
        assert "pickle" not in message and "Traceback" not in message, (case, message)
    with pytest.raises(ResultsError, match="no such results file"):
        load_results(tmp_path / "missing.npz")


def test_results_carry_typed_settings(coarse):
    assert isinstance(coarse.settings, Settings)
    for name, p in coarse.pinches.items():
        assert p.settings == coarse.settings.for_pinch(name)
        assert {f.name for f in fields(p.settings)} <= set(p.settings.to_dict())
