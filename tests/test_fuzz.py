"""Damaged copies of real hand models load or fail with one clean line, never a traceback.

Each case takes a real model (the paper's cases, the test fixtures, the shared hands when
present), damages it with one seeded mutation and loads it with ``load_hand``; a sample of
cases also goes through ``handpinch info`` and ``handpinch evaluate`` in-process. Every case
must end in success or a HandpinchError whose message is one line naming the file, with
nothing from the C++ parsers on the terminal, within a time limit.

The mutated file is written into a hard-linked mirror of the model's folder, so meshes and
MJCF includes resolve as they do for the real file (symbolic links would resolve outside the
folder and be refused). ``HANDPINCH_FUZZ_LONG=5000`` runs 5,000 cases instead of the usual few
hundred; a failure's test id names the model, the mutation and the seed.
"""

from __future__ import annotations

import os
import random
import re
import shutil
import signal
import time
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from handpinch.cli import main
from handpinch.errors import HandpinchError
from handpinch.load import load_hand
from hands_catalog import MODELS, REPO, SHARED, shared

NORMAL_CASES = 330
CASE_COUNT = int(os.environ.get("HANDPINCH_FUZZ_LONG") or NORMAL_CASES)
LIMIT_S = 10.0
# Every INFO_EVERY-th case also runs `handpinch info`, every EVALUATE_EVERY-th `evaluate`.
INFO_EVERY, EVALUATE_EVERY = 2, 4

SOURCES = {
    "case1": REPO / "urdf" / "case1.urdf",
    "case4": REPO / "urdf" / "case4.urdf",
    "mini_urdf": MODELS / "mini_hand.urdf",
    "mini_mjcf": MODELS / "mini_hand.xml",
    **{name: Path(rel) for name, (rel, _, _) in SHARED.items()},  # relative: resolved by shared()
}

BAD_NUMBERS = ("nan", "inf", "-inf", "1e400", "", "1e-400", "-1e400", "NaN", "1e308",
               "99999999999999999999", "-9223372036854775809", "4294967296", "0x10", "1,5", "--1")
JOINT_TYPES = ("bogus", "", "Revolute", "floating", "planar", "spherical", "fixed",
               "continuous", "prismatic", "revolute", "hinge", "slide", "ball", "free")
REFERENCES = ("link", "joint", "joint1", "joint2", "body", "body1", "body2", "mesh", "class",
              "childclass", "material", "site")
NUMBER = re.compile(r"(?<=[\s\"'])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?=[\s\"'])")
LIMIT_ATTR = re.compile(r"\b(lower|upper|range|effort|velocity|multiplier|offset|polycoef)=\"[^\"]*\"")


# --------------------------------------------------------------------------- mutations


def _numbers(text: str, rng: random.Random, spans: list[tuple[int, int]]) -> str:
    if not spans:
        return text
    for start, end in sorted(rng.sample(spans, min(len(spans), rng.randint(1, 3))), reverse=True):
        text = text[:start] + rng.choice(BAD_NUMBERS) + text[end:]
    return text


def m_number(text: str, rng: random.Random) -> str:
    """A few numbers anywhere (origins, axes, inertias, limits) become nan / inf / '' / ..."""
    return _numbers(text, rng, [m.span() for m in NUMBER.finditer(text)])


def m_limit(text: str, rng: random.Random) -> str:
    """A few numbers of limits, ranges and couplings become nan / inf / '' / ..."""
    spans = [(a.start() + m.start(), a.start() + m.end())
             for a in LIMIT_ATTR.finditer(text) for m in NUMBER.finditer(a.group(0))]
    return _numbers(text, rng, spans)


def m_truncate(text: str, rng: random.Random) -> str:
    data = text.encode("utf-8")
    return data[: rng.randrange(len(data))].decode("utf-8", errors="ignore")


def m_drop_chars(text: str, rng: random.Random) -> str:
    for _ in range(rng.randint(1, 6)):
        at = rng.randrange(len(text))
        text = text[:at] + text[at + rng.randint(1, 3):]
    return text


def _elements(root: ET.Element) -> list[tuple[ET.Element, ET.Element]]:
    """(parent, child) pairs below the root, in document order."""
    return [(parent, child) for parent in root.iter() for child in parent]


def m_joint_type(root: ET.Element, rng: random.Random) -> None:
    joints = [e for e in root.iter("joint") if e.get("type") is not None or e.get("axis") is not None]
    if joints:
        rng.choice(joints).set("type", rng.choice(JOINT_TYPES))


def m_dangling(root: ET.Element, rng: random.Random) -> None:
    """A reference (parent/child link, mimic joint, joint1, mesh, class) names nothing, or a
    named element is renamed so that references to it dangle."""
    refs = [(e, k) for e in root.iter() for k in REFERENCES if e.get(k) is not None]
    named = [e for e in root.iter() if e.get("name") is not None]
    if refs and (not named or rng.random() < 0.6):
        element, key = rng.choice(refs)
        element.set(key, "ghost_" + (element.get(key) or ""))
    elif named:
        rng.choice(named).set("name", "renamed")


def m_duplicate(root: ET.Element, rng: random.Random) -> None:
    by_tag: dict[str, list[ET.Element]] = {}
    for e in root.iter():
        if e.get("name") is not None:
            by_tag.setdefault(e.tag, []).append(e)
    groups = [g for g in by_tag.values() if len(g) > 1]
    if groups:
        a, b = rng.sample(rng.choice(groups), 2)
        a.set("name", b.get("name"))


def m_swap_attributes(root: ET.Element, rng: random.Random) -> None:
    """Two attribute values of one element trade places (lower/upper, xyz/rpy, link/name)."""
    many = [e for e in root.iter() if len(e.attrib) > 1]
    if many:
        e = rng.choice(many)
        k1, k2 = rng.sample(sorted(e.attrib), 2)
        v1, v2 = e.get(k1), e.get(k2)
        e.set(k1, v2)
        e.set(k2, v1)


def m_delete_element(root: ET.Element, rng: random.Random) -> None:
    pairs = _elements(root)
    if pairs:
        parent, child = rng.choice(pairs)
        parent.remove(child)


def m_drop_attribute(root: ET.Element, rng: random.Random) -> None:
    having = [e for e in root.iter() if e.attrib]
    if having:
        e = rng.choice(having)
        del e.attrib[rng.choice(sorted(e.attrib))]


TEXT_MUTATIONS = {"number": m_number, "limit": m_limit, "truncate": m_truncate, "drop_chars": m_drop_chars}
TREE_MUTATIONS = {"joint_type": m_joint_type, "dangling": m_dangling, "duplicate": m_duplicate,
                  "swap_attributes": m_swap_attributes, "delete_element": m_delete_element,
                  "drop_attribute": m_drop_attribute}
MUTATIONS = (*TEXT_MUTATIONS, *TREE_MUTATIONS)


def mutate(text: str, mutation: str, rng: random.Random) -> str:
    """The model text damaged by one mutation."""
    if mutation in TEXT_MUTATIONS:
        return TEXT_MUTATIONS[mutation](text, rng)
    root = ET.fromstring(text)
    TREE_MUTATIONS[mutation](root, rng)
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class Case:
    index: int
    source: str
    mutation: str

    @property
    def id(self) -> str:
        return f"{self.source}-{self.mutation}-seed{self.index}"


def _cases(count: int) -> list[Case]:
    # Consecutive cases cycle through the models, then the mutations: every pair occurs early.
    names, n = list(SOURCES), len(SOURCES)
    return [Case(i, names[i % n], MUTATIONS[(i // n) % len(MUTATIONS)]) for i in range(count)]


CASES = _cases(CASE_COUNT)


def _source_path(name: str) -> Path:
    rel = SOURCES[name]
    return rel if rel.is_absolute() else shared(str(rel))


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels() -> None:
    """Compile (or load) the converged measure's kernels before any case is timed: the first
    run after installing compiles them once, in about 20 s, which is no case's own time."""
    from handpinch import load_hand
    from handpinch.evaluate import evaluate

    evaluate(load_hand(SOURCES["case1"]), pinches=("alignment", "tip"), step_deg=45.0, samples=None)


@pytest.fixture(scope="session")
def mirrors(tmp_path_factory) -> Callable[[Path], Path]:
    """Model folder -> its hard-linked (or copied) mirror under a session temporary folder."""
    made: dict[Path, Path] = {}
    base = tmp_path_factory.mktemp("fuzz_models")

    def link_or_copy(src: str, dst: str) -> None:
        try:
            os.link(src, dst)
        except OSError:  # another file system
            shutil.copy2(src, dst)

    def get(folder: Path) -> Path:
        if folder not in made:
            target = base / f"m{len(made)}" / folder.name
            shutil.copytree(folder, target, copy_function=link_or_copy, symlinks=False)
            made[folder] = target
        return made[folder]

    return get


class CaseTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise CaseTimeout(f"case took longer than {LIMIT_S} s")


def _timed(fn):
    """Run fn under a SIGALRM limit; returns (result, seconds)."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, LIMIT_S)
    start = time.perf_counter()
    try:
        return fn(), time.perf_counter() - start
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _load(path: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            load_hand(path)
            error = None
        except HandpinchError as exc:
            error = exc
    return error, [str(w.message) for w in caught]


def _check_cli(argv: list[str], capfd) -> None:
    with warnings.catch_warnings(record=True) as caught:  # the CLI prints each as one line
        warnings.simplefilter("always")
        code, seconds = _timed(lambda: main(argv))
    out, err = capfd.readouterr()
    for w in caught:
        assert "\n" not in str(w.message).strip(), str(w.message)
    assert seconds < LIMIT_S, f"{argv[0]} took {seconds:.1f} s"
    assert code in (0, 2), (code, err)
    lines = err.splitlines()
    assert "Traceback" not in err and "Traceback" not in out
    if code == 2:
        assert len(lines) == 1, err
        assert lines[0].startswith("handpinch: error: ")
    else:
        noise = [line for line in lines if not line.startswith(("handpinch: warning: ", "wrote "))]
        assert not noise, err


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_damaged_model(case: Case, mirrors, capfd):
    original = _source_path(case.source)
    folder = mirrors(original.parent)
    rng = random.Random(case.id)
    text = mutate(original.read_text(encoding="utf-8"), case.mutation, rng)
    path = folder / f"fuzz_{case.index}{original.suffix}"
    path.write_text(text, encoding="utf-8")
    capfd.readouterr()

    (error, warned), seconds = _timed(lambda: _load(path))
    out, err = capfd.readouterr()
    assert seconds < LIMIT_S, f"load_hand took {seconds:.1f} s"
    assert out == "" and err == "", f"printed to the terminal: {out!r} {err!r}"
    for message in warned:
        assert "\n" not in message.strip(), message
    if error is not None:
        message = str(error)
        assert "\n" not in message.strip(), message
        assert path.name in message, message
        assert "at line" not in message and ".cpp" not in message, message

    if case.index % INFO_EVERY == 0:
        _check_cli(["info", str(path)], capfd)
    if case.index % EVALUATE_EVERY == 0:
        _check_cli(["evaluate", str(path), "--step", "45", "--samples", "grid", "--pinch", "alignment,tip", "--quiet"], capfd)


def test_cases_cover_every_model_and_mutation():
    if CASE_COUNT < len(SOURCES) * len(MUTATIONS):
        pytest.skip("fewer cases asked for than model-mutation pairs")
    pairs = {(c.source, c.mutation) for c in CASES}
    assert len(pairs) == len(SOURCES) * len(MUTATIONS)


def test_mutations_change_the_model():
    for name in ("mini_hand.urdf", "mini_hand.xml"):
        text = (MODELS / name).read_text(encoding="utf-8")
        for mutation in MUTATIONS:
            same = text if mutation in TEXT_MUTATIONS else ET.tostring(ET.fromstring(text), encoding="unicode")
            changed = [mutate(text, mutation, random.Random(f"{mutation}{k}")) for k in range(5)]
            assert any(c != same for c in changed), (name, mutation)
