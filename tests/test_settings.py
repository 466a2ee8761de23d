"""Typed settings: defaults from paper.py alone, validation naming the field, dict round trip."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import textwrap
import tokenize
from dataclasses import fields, replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from handpinch import paper
from handpinch.errors import OptionError
from handpinch.settings import (
    OPTIONS,
    PINCH_SETTINGS,
    AlignmentSettings,
    GridSettings,
    LateralSettings,
    MeasureSettings,
    NoThumbSettings,
    Settings,
    TipSettings,
)

SRC = Path(__file__).resolve().parents[1] / "src"


# --------------------------------------------------------------------------- defaults


def test_defaults_are_the_papers():
    s = Settings()
    assert s.grid == GridSettings(paper.RESOLUTION, None)
    assert (s.alignment.eps, s.alignment.overlap) == (paper.ALIGNMENT_EPS, paper.ALIGNMENT_OVERLAP)
    assert s.lateral.spans_hl == paper.LATERAL.spans_hl and s.lateral.eps_hl == paper.LATERAL.eps_hl
    assert s.lateral.samples == paper.LATERAL_SAMPLES
    assert s.tip.spans_hl == paper.TIP.spans_hl and s.tip.eps_hl == paper.TIP.eps_hl
    assert s.tip.finger_ranges == {} and s.tip.full_denominator is paper.TIP_FULL_DENOMINATOR
    assert s.for_pinch("no_thumb").reference == paper.NO_THUMB_REFERENCE
    assert s.measure == MeasureSettings(paper.MEASURE, paper.CONVERGED_DEFAULT_SAMPLES, paper.CONVERGED_SEED, paper.CONVERGED_REPLICATES,
                                        paper.CONVERGED_ANGLE_TOL, paper.CONVERGED_CONTACT_TOL_HL,
                                        paper.CONVERGED_SEEDS)
    assert s.measure.kind == "paper" and paper.MEASURES == ("paper", "converged")
    # Spans are k * step, as the detectors and the paper's loops compute them.
    assert paper.TIP.spans_hl[-1] == 12 * 0.1 and len(paper.LATERAL.spans_hl) == 11


_PATCHED = """
# The package's __init__ imports evaluate (and so settings) at once; a bare package object lets
# paper be patched before any module that reads it is imported.
import importlib.util, sys, types
bare = types.ModuleType("handpinch")
bare.__path__ = list(importlib.util.find_spec("handpinch").submodule_search_locations)
sys.modules["handpinch"] = bare
import handpinch.paper as paper
paper.RESOLUTION = "res2"
paper.ALIGNMENT_EPS = 3e-4
paper.ALIGNMENT_OVERLAP = "closed"
paper.NO_THUMB_REFERENCE = "middle"
paper.LATERAL = paper.SpanSweep("res2", eps_hl=7e-4, span_max_hl=0.4, span_step_hl=0.2)
paper.LATERAL_SAMPLES = 5
paper.TIP = paper.SpanSweep("res2", eps_hl=9e-4, span_max_hl=0.5, span_step_hl=0.25)
paper.TIP_FULL_DENOMINATOR = False
paper.MEASURE = "converged"
paper.CONVERGED_DEFAULT_SAMPLES = 512
paper.CONVERGED_SEED = 5
paper.CONVERGED_REPLICATES = 8
paper.CONVERGED_ANGLE_TOL = 2e-6
paper.CONVERGED_CONTACT_TOL_HL = 3e-9
paper.CONVERGED_SEEDS = 2

import inspect, json
import numpy as np
from handpinch.settings import Settings
from handpinch.detect.alignment import aligned_pairs, detect_alignment
from handpinch.detect.lateral import detect_lateral, lateral_pairs
from handpinch.detect.tip import detect_tip, tip_pairs

def default(f, name):
    return inspect.signature(f).parameters[name].default

s = Settings()
pts = np.zeros((1, 3)), np.ones((1, 3))
print(json.dumps({
    "settings": s.to_dict(),
    "no_thumb": s.for_pinch("no_thumb").to_dict(),
    "alignment_eps": [default(f, "eps") for f in (detect_alignment, aligned_pairs)],
    "alignment_overlap": [default(f, "overlap") for f in (detect_alignment, aligned_pairs)],
    "lateral_eps": [default(f, "eps") for f in (detect_lateral, lateral_pairs)],
    "lateral_samples": [default(f, "samples") for f in (detect_lateral, lateral_pairs)],
    "tip_eps": [default(f, "eps") for f in (detect_tip, tip_pairs)],
    "lateral_spans": detect_lateral(*pts, np.zeros((1, 3, 3))).spans.tolist(),
    "tip_spans": detect_tip(*pts, {"index": pts}).spans.tolist(),
}))
"""


def test_each_default_is_defined_once_in_paper():
    """Patch paper's constants before anything reads them: every default follows."""
    env_path = str(SRC)
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(_PATCHED)], capture_output=True, text=True,
                         env={"PYTHONPATH": env_path, "PATH": ""}, timeout=120, check=True)
    got = json.loads(out.stdout)
    assert got["settings"] == {
        "resolution": "res2", "step_deg": None, "eps": 3e-4, "overlap": "closed",
        "lateral": {"eps_hl": 7e-4, "spans_hl": [0.0, 0.2, 0.4], "samples": 5},
        "tip": {"eps_hl": 9e-4, "spans_hl": [0.0, 0.25, 0.5], "finger_ranges": {}, "full_denominator": False},
        "measure": {"kind": "converged", "samples": 512, "seed": 5, "replicates": 8, "angle_tol": 2e-6,
                    "contact_tol_hl": 3e-9, "seeds": 2},
    }
    assert got["no_thumb"]["reference"] == "middle"
    assert got["alignment_eps"] == [3e-4, 3e-4] and got["alignment_overlap"] == ["closed", "closed"]
    assert got["lateral_eps"] == [7e-4, 7e-4] and got["lateral_samples"] == [5, 5]
    assert got["tip_eps"] == [9e-4, 9e-4]
    assert got["lateral_spans"] == [0.0, 0.2, 0.4] and got["tip_spans"] == [0.0, 0.25, 0.5]


def _code_tokens(path: Path):
    """The tokens of a module other than strings and comments (docstrings and text are free)."""
    skip = {tokenize.STRING, tokenize.COMMENT}
    skip |= {getattr(tokenize, n) for n in ("FSTRING_START", "FSTRING_MIDDLE", "FSTRING_END") if hasattr(tokenize, n)}
    return [t for t in tokenize.generate_tokens(io.StringIO(path.read_text()).readline) if t.type not in skip]


def _value(literal: str) -> float:
    """The value of a Python number literal (decimal, float, or 0x / 0o / 0b integer)."""
    text = literal.replace("_", "").lower()
    if text.endswith("j"):
        return float("nan")  # an imaginary literal is never a default of ours
    return float(int(text, 0)) if text[:2] in ("0x", "0o", "0b") else float(text)


def _spelled_defaults(path: Path) -> list[str]:
    """Where the code of ``path`` spells a default: the paper's tolerance, a span range or a
    sample count given as a number (``1e-5``, ``spans(1.0, 0.1)``, ``samples: int = 11``)."""
    tokens = _code_tokens(path)
    found = []
    for k, t in enumerate(tokens):
        after = tokens[k + 1:k + 5]
        if t.type == tokenize.NUMBER and _value(t.string) == paper.EPS:
            found.append(f"{t.start[0]}: {t.string}")
        elif t.type == tokenize.NAME and t.string in ("spans", "make_spans", "span_values") and \
                len(after) > 1 and after[0].string == "(" and after[1].type == tokenize.NUMBER:
            found.append(f"{t.start[0]}: {t.string}({after[1].string}, ...)")
        elif t.type == tokenize.NAME and t.string == "samples":
            eq = next((i for i, u in enumerate(after) if u.string == "="), None)
            if eq is not None and eq + 1 < len(after) and after[eq + 1].type == tokenize.NUMBER:
                found.append(f"{t.start[0]}: samples = {after[eq + 1].string}")
    return found


#: paper.py is where the defaults are spelled; everything else reads them from it (the CLI's
#: parser included).
_NOT_CHECKED = {"paper.py"}


def test_no_default_is_spelled_outside_paper():
    """No tolerance literal, span range or sample count in the code of src/ besides paper.py."""
    found = [f"{path.relative_to(SRC)}:{where}"
             for path in sorted((SRC / "handpinch").rglob("*.py")) if path.name not in _NOT_CHECKED
             for where in _spelled_defaults(path)]
    assert not found, "defaults spelled outside paper.py:\n" + "\n".join(found)


def test_the_check_finds_what_it_looks_for(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('"""1e-5 in a docstring is fine."""\n'
                   "def f(eps=1e-5, samples: int = 11):  # 1e-5 in a comment too\n"
                   "    return spans(1.0, 0.1), g(samples=11), 1.0e-5\n")
    assert [w.split(": ", 1)[1] for w in _spelled_defaults(bad)] == [
        "1e-5", "samples = 11", "spans(1.0, ...)", "samples = 11", "1.0e-5"]


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(("build", "option", "words"), [
    (lambda: AlignmentSettings(eps=0.0), "alignment.eps", "positive finite"),
    (lambda: AlignmentSettings(eps=math.inf), "alignment.eps", "positive finite"),
    (lambda: AlignmentSettings(eps=math.nan), "alignment.eps", "positive finite"),
    (lambda: AlignmentSettings(eps="1e-5"), "alignment.eps", "positive finite"),
    (lambda: AlignmentSettings(overlap="half"), "alignment.overlap", "'open' or 'closed'"),
    (lambda: NoThumbSettings(reference=""), "no_thumb.reference", "digit name"),
    (lambda: GridSettings(resolution="res6"), "grid.resolution", "res1, res2, res3, res4, res5"),
    (lambda: GridSettings(resolution=None), "grid.resolution", "res1, res2, res3, res4, res5"),
    (lambda: GridSettings(step_deg=-5), "grid.step_deg", "positive finite"),
    (lambda: LateralSettings(eps_hl=-1e-5), "lateral.eps_hl", "positive finite"),
    (lambda: LateralSettings(spans_hl=()), "lateral.spans_hl", "at least one span"),
    (lambda: LateralSettings(spans_hl=(0.1, -0.2)), "lateral.spans_hl", ">= 0"),
    (lambda: LateralSettings(spans_hl=(0.1, math.nan)), "lateral.spans_hl", "finite"),
    (lambda: LateralSettings(spans_hl=0.5), "lateral.spans_hl", "sequence"),
    (lambda: LateralSettings(samples=1), "lateral.samples", ">= 2"),
    (lambda: LateralSettings(samples=2.5), "lateral.samples", "whole number"),
    (lambda: LateralSettings(samples=True), "lateral.samples", "whole number"),
    (lambda: TipSettings(spans_hl=[]), "tip.spans_hl", "at least one span"),
    (lambda: TipSettings(full_denominator=1), "tip.full_denominator", "true or false"),
    (lambda: TipSettings(finger_ranges={"mcp_fe": (0.5, 0.1)}), "tip.finger_ranges", "lower <= upper"),
    (lambda: TipSettings(finger_ranges={"mcp_fe": (0.0,)}), "tip.finger_ranges", "(lower, upper)"),
    (lambda: TipSettings(finger_ranges=[("mcp_fe", (0, 1))]), "tip.finger_ranges", "must map"),
    (lambda: MeasureSettings(kind="exact"), "measure.kind", "paper, converged"),
    (lambda: MeasureSettings(samples=15), "measure.samples", ">= 16"),
    (lambda: MeasureSettings(samples=64.5), "measure.samples", "whole number"),
    (lambda: MeasureSettings(samples=True), "measure.samples", "whole number"),
    (lambda: MeasureSettings(seed=-1), "measure.seed", ">= 0"),
    (lambda: MeasureSettings(replicates=1), "measure.replicates", ">= 2"),
    (lambda: MeasureSettings(samples=32, replicates=33), "measure.replicates", "at most samples (32)"),
    (lambda: MeasureSettings(angle_tol=0.0), "measure.angle_tol", "positive finite"),
    (lambda: MeasureSettings(angle_tol=0.1), "measure.angle_tol", "below 0.1"),
    (lambda: MeasureSettings(angle_tol=math.inf), "measure.angle_tol", "positive finite"),
    (lambda: MeasureSettings(contact_tol_hl=-1e-9), "measure.contact_tol_hl", "positive finite"),
    (lambda: MeasureSettings(seeds=0), "measure.seeds", ">= 1"),
    (lambda: Settings(measure="exact"), "measure", "paper, converged"),
    (lambda: Settings(samples=8), "samples", ">= 16"),
    (lambda: Settings(samples=20, replicates=32), "replicates", "at most samples"),
    (lambda: Settings(contact_tol=0), "contact_tol", "positive finite"),
    (lambda: Settings(measure=GridSettings()), "measure", "must be a MeasureSettings"),
    (lambda: Settings.from_dict({"measure": {"kind": "converged", "samples": 3}}), "measure.samples", ">= 16"),
    (lambda: Settings(tip=LateralSettings()), "tip", "must be a TipSettings"),
    (lambda: Settings(colour="red"), "colour", "unknown option"),
    (lambda: Settings(lateral_eps=0), "lateral_eps", "positive finite"),
    (lambda: Settings(overlap="x"), "overlap", "'open' or 'closed'"),
    (lambda: Settings.from_dict({"lateral": {"eps": 1e-5}}), "lateral.eps", "unknown setting"),
    (lambda: Settings.from_dict({"colour": 1}), "colour", "unknown setting"),
    (lambda: Settings.from_dict({"tip": [1, 2]}), "tip", "must be a mapping"),
    (lambda: Settings.from_dict([1]), "settings", "must be a mapping"),
])
def test_invalid_values_name_the_field(build, option, words):
    with pytest.raises(OptionError) as info:
        build()
    assert info.value.option == option, str(info.value)
    assert words in info.value.message
    assert isinstance(info.value, ValueError)


def test_step_replaces_the_preset():
    grid = GridSettings(resolution="res3", step_deg=5)
    assert grid == GridSettings(step_deg=5.0) and grid.resolution is None
    assert Settings(step_deg=5).to_dict()["resolution"] is None


def test_flat_options_map_onto_the_families():
    ranges = {"mcp_fe": (-1.0, 0.0)}
    s = Settings().with_options(resolution="res2", eps=2e-5, overlap="closed", lateral_eps=3e-5,
                                lateral_spans=[0.5], lateral_samples=4, tip_eps=4e-5, tip_spans=(0.1, 0.3),
                                tip_ranges=ranges, tip_full_denominator=False)
    assert s.grid == GridSettings("res2") and s.alignment == AlignmentSettings(2e-5, "closed")
    assert s.lateral == LateralSettings(3e-5, (0.5,), 4)
    assert s.tip == TipSettings(4e-5, (0.1, 0.3), ranges, False)
    assert set(OPTIONS) == {"resolution", "step_deg", "eps", "overlap", "lateral_eps", "lateral_spans",
                            "lateral_samples", "tip_eps", "tip_spans", "tip_ranges", "tip_full_denominator",
                            "measure", "samples", "seed", "replicates", "angle_tol", "contact_tol"}
    for family, name in OPTIONS.values():
        assert name in {f.name for f in fields(getattr(s, family))}


def test_measure_options():
    s = Settings().with_options(measure="converged", samples=256, seed=2, replicates=8, angle_tol=1e-5,
                                contact_tol=1e-8)
    assert s.measure == MeasureSettings("converged", 256, 2, 8, 1e-5, 1e-8, paper.CONVERGED_SEEDS)
    # ``measure`` names both the family and the flat option of its kind: the kind alone changes.
    assert s.with_options(measure="paper").measure == replace(s.measure, kind="paper")
    assert Settings(measure="converged") == Settings(measure=MeasureSettings(kind="converged"))
    assert Settings(measure=MeasureSettings(samples=64), seed=9).measure == MeasureSettings(samples=64, seed=9)
    assert isinstance(s.measure.samples, int) and isinstance(s.measure.angle_tol, float)
    assert MeasureSettings(samples=64.0).samples == 64 and MeasureSettings(replicates=40).replicates == 40
    # The measure is no pinch's: the pinches' settings do not change with it.
    assert all(s.for_pinch(p) == Settings().for_pinch(p) for p in PINCH_SETTINGS)


def test_settings_are_frozen():
    s = Settings()
    with pytest.raises(AttributeError):
        s.grid = GridSettings()  # type: ignore[misc]
    with pytest.raises(AttributeError):
        s.tip.eps_hl = 1.0  # type: ignore[misc]
    assert hash(s) == hash(Settings())


def test_for_pinch_gives_each_pinch_its_type():
    s = Settings()
    for pinch, kind in PINCH_SETTINGS.items():
        assert type(s.for_pinch(pinch)) is kind
    assert s.for_pinch("no_thumb") != s.alignment  # the reference is part of it


# --------------------------------------------------------------------------- dict form


def test_dict_form_is_the_json_contract():
    d = Settings().to_dict()
    assert set(d) == {"resolution", "step_deg", "eps", "overlap", "lateral", "tip", "measure"}
    assert set(d["lateral"]) == {"eps_hl", "spans_hl", "samples"}
    assert set(d["measure"]) == {"kind", "samples", "seed", "replicates", "angle_tol", "contact_tol_hl", "seeds"}
    assert set(d["tip"]) == {"eps_hl", "spans_hl", "finger_ranges", "full_denominator"}
    assert json.loads(json.dumps(d)) == d


def test_missing_families_take_defaults():
    assert Settings.from_dict({}) == Settings()
    assert Settings.from_dict({"eps": 1e-3, "tip": {"eps_hl": 2e-3}}) == Settings(eps=1e-3, tip_eps=2e-3)
    # Settings written before the measure existed read as the paper's measure.
    old = {k: v for k, v in Settings(eps=1e-3).to_dict().items() if k != "measure"}
    assert Settings.from_dict(old) == Settings(eps=1e-3) and Settings.from_dict(old).measure.kind == "paper"
    assert Settings.from_dict({"measure": {"kind": "converged"}}).measure == MeasureSettings("converged")


_spans = st.lists(st.floats(0, 5, allow_nan=False), min_size=1, max_size=5)
_eps = st.floats(1e-12, 1.0, allow_nan=False)
_range = st.tuples(st.floats(-3, 0), st.floats(0, 3))


@st.composite
def settings(draw):
    step = draw(st.none() | st.floats(0.5, 90))
    return Settings(
        grid=GridSettings(draw(st.sampled_from(["res1", "res2", "res3"])), step),
        alignment=AlignmentSettings(draw(_eps), draw(st.sampled_from(["open", "closed"]))),
        lateral=LateralSettings(draw(_eps), tuple(draw(_spans)), draw(st.integers(2, 30))),
        tip=TipSettings(draw(_eps), tuple(draw(_spans)),
                        draw(st.dictionaries(st.sampled_from(["mcp_fe", "pip_fe", "mcp_aa"]), _range)),
                        draw(st.booleans())),
        measure=MeasureSettings(draw(st.sampled_from(["paper", "converged"])),
                                draw(st.none() | st.integers(64, 1 << 20)), draw(st.integers(0, 2**31)),
                                draw(st.integers(2, 64)), draw(st.floats(1e-12, 0.099)), draw(_eps),
                                draw(st.integers(1, 16))),
    )


@given(settings())
def test_round_trip_through_json(s):
    assert Settings.from_dict(s.to_dict()) == s
    assert Settings.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    for pinch, kind in PINCH_SETTINGS.items():
        typed = s.for_pinch(pinch)
        assert kind.from_dict(json.loads(json.dumps(typed.to_dict()))) == typed


def test_round_trip_of_defaults_and_replace():
    s = Settings()
    assert Settings.from_dict(s.to_dict()) == s
    t = replace(s, tip=replace(s.tip, finger_ranges=paper.TIP_FINGER_RANGE))
    assert Settings.from_dict(t.to_dict()) == t != s
