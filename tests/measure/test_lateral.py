"""Converged lateral pinch: proofs checked on recomputed positions, the brute-force twin, bounds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handpinch.errors import OptionError
from handpinch.grid import JointGrid
from handpinch.measure._lateral_polygon import Segs, intervals, prove, slab_empty
from handpinch.measure.chain import ChainModel, chain_model
from handpinch.measure.lateral import lateral_holds, search_lateral
from handpinch.measure.samples import grid_samples, sobol_samples
from handpinch.measure.search import SpanSearch
from hands_catalog import needs_shared, shared
from reference.converged_lateral import converged_lateral_reference

SPANS = np.array([0.0, 0.1, 0.2, 0.3, 0.5, 0.7])


@pytest.fixture(scope="module")
def chains(case1) -> dict[str, ChainModel]:
    return {d: chain_model(case1, d) for d in ("thumb", "index")}


def seeds(hand, digit: str, step: float) -> np.ndarray:
    return grid_samples(JointGrid.for_digit(hand.digit(digit), step_deg=step)).angles


def pair(chains, sample_is_thumb: bool):
    return (chains["thumb"], chains["index"]) if sample_is_thumb else (chains["index"], chains["thumb"])


def assert_proofs_hold(out: SpanSearch, sample_q, chains, sample_is_thumb: bool, tol: float) -> None:
    """Every proof, recomputed from the joint values with ChainModel.positions, meets every condition."""
    thumb, index = chains["thumb"], chains["index"]
    partner = index if sample_is_thumb else thumb
    s_idx, k_idx, rows = np.nonzero(out.proven)
    assert np.isnan(out.partner_q[~out.proven]).all() and np.isnan(out.extra["s1"][~out.proven]).all()
    qb = out.partner_q[s_idx, k_idx, rows]
    assert np.all(qb >= partner.lower) and np.all(qb <= partner.upper)
    tq, iq = (sample_q[rows], qb) if sample_is_thumb else (qb, sample_q[rows])
    tp, ip = thumb.positions(tq, (thumb.distal, thumb.tip)), index.positions(iq, index.points)
    a = np.stack([ip[f] for f in index.points[:-1]], axis=1)[np.arange(rows.size), k_idx]
    b = np.stack([ip[f] for f in index.points[1:]], axis=1)[np.arange(rows.size), k_idx]
    s1, s2 = out.extra["s1"][s_idx, k_idx, rows], out.extra["s2"][s_idx, k_idx, rows]
    assert np.all((s1 >= 0) & (s1 <= 1) & (s2 >= 0) & (s2 <= 1))
    ok = lateral_holds(tp[thumb.distal], tp[thumb.tip], a, b, s1, s2, out.spans[s_idx], tol)
    assert ok.all(), f"{(~ok).sum()} of {ok.size} proofs fail"


@pytest.mark.parametrize("sample_is_thumb", [True, False])
def test_against_the_brute_force_twin(case1, chains, sample_is_thumb):
    sample, partner = pair(chains, sample_is_thumb)
    q = sobol_samples(sample.lower, sample.upper, 64, seed=3).angles
    coarse = seeds(case1, partner.digit, 30.0)
    out = search_lateral(q, sample, partner, coarse, SPANS, sample_is_thumb=sample_is_thumb)
    assert_proofs_hold(out, q, chains, sample_is_thumb, tol=1e-9)
    assert not (out.proven & ~out.possible).any()
    fine = seeds(case1, partner.digit, 10.0 if sample_is_thumb else 15.0)
    found, roomy = converged_lateral_reference(q, sample, partner, fine, SPANS,
                                               sample_is_thumb=sample_is_thumb)
    assert roomy.sum() > 50 and found.sum() > roomy.sum()  # not vacuous
    # A lattice edge crossing the span is a solution: never excluded (the bound is rigorous).
    assert not (found & ~out.possible).any()
    # A solution with 0.02 HL of slack in every condition is found from the coarse seeds.
    missed = roomy & ~out.proven
    assert not missed.any(), f"{missed.sum()} of {roomy.sum()} roomy twin detections not proven"
    # And the fine twin's crossings are nearly all proven (115 of 115 and 301 of 302 when written;
    # a crossing with no slack can sit on the edge of a condition, where no start reaches it).
    assert (found & out.proven).sum() >= 0.97 * found.sum()


def test_proofs_hold_on_case4(case4):
    thumb, index = chain_model(case4, "thumb"), chain_model(case4, "index")
    q = sobol_samples(thumb.lower, thumb.upper, 64, seed=1).angles
    out = search_lateral(q, thumb, index, seeds(case4, "index", 30.0), SPANS, sample_is_thumb=True)
    assert out.proven.shape == (SPANS.size, 3, 64) and out.partner_q.shape == (SPANS.size, 3, 64, 4)
    assert out.proven.any(axis=2).all(axis=1)[1:4].all()  # every phalanx somewhere at mid spans
    assert_proofs_hold(out, q, {"thumb": thumb, "index": index}, True, tol=1e-9)


# Six decimals: a lattice evaluated in floating point cannot see what 1e-130 changes.
lines = st.floats(-1.0, 1.0, allow_nan=False).map(lambda x: round(x, 6))
vec = st.tuples(lines, lines, lines)


@settings(max_examples=40, deadline=None)
@given(p0=vec, u=vec, q0=vec, w=vec, rho=st.sampled_from([-1e-9, 0.0, 0.05]))
def test_polygon_interval_against_a_dense_lattice(p0, u, q0, w, rho):
    t = Segs(np.array([p0]), np.array([u]) * 0.4)
    i = Segs(np.array([q0]), np.array([w]) * 0.4)
    feasible, lo, hi, s_lo, s_hi = intervals(t, i, rho)
    s = np.linspace(0, 1, 101)
    s1, s2 = (m.reshape(-1) for m in np.meshgrid(s, s, indexing="ij"))
    p = t.p0 + s1[:, None] * t.u
    q = i.p0 + s2[:, None] * i.u
    x_lo, x_hi = min(i.p0[0, 0], i.p1[0, 0]) - rho, max(i.p0[0, 0], i.p1[0, 0]) + rho
    inside = (p[:, 1] - q[:, 1] >= -rho) & (p[:, 0] >= x_lo) & (p[:, 0] <= x_hi)
    f = np.linalg.norm(p - q, axis=1)
    if inside.any():
        assert feasible[0]
        assert lo[0] <= f[inside].min() + 1e-12 and hi[0] >= f[inside].max() - 1e-12
    if feasible[0]:
        # The interval's ends are attained at its points, which meet the (relaxed) conditions.
        for sp, value in ((s_lo[0], lo[0]), (s_hi[0], hi[0])):
            assert np.all(sp >= -1e-12) and np.all(sp <= 1 + 1e-12)
            pp, qq = t.p0[0] + sp[0] * t.u[0], i.p0[0] + sp[1] * i.u[0]
            assert abs(np.linalg.norm(pp - qq) - value) < 1e-12
            assert pp[1] - qq[1] >= -rho - 1e-12 and x_lo - 1e-12 <= pp[0] <= x_hi + 1e-12


@st.composite
def runs(draw):
    sample_is_thumb = draw(st.booleans())
    step = draw(st.sampled_from([45.0, 60.0]))
    seed = draw(st.integers(0, 50))
    spans = np.array(sorted(draw(st.sets(st.sampled_from([0.0, 0.05, 0.15, 0.25, 0.4, 0.6]),
                                         min_size=1, max_size=4))))
    pin = draw(st.booleans())
    return sample_is_thumb, step, seed, spans, pin


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(run=runs())
def test_bounds_boxes_and_refinement(case1, chains, run):
    sample_is_thumb, step, seed, spans, pin = run
    sample, partner = pair(chains, sample_is_thumb)
    q = sobol_samples(sample.lower, sample.upper, 16, seed=seed).angles
    lower = upper = None
    if pin:  # a per-row box: the first partner joint pinned to a value per sample
        rng = np.random.default_rng(seed)
        lower = np.broadcast_to(partner.lower, (q.shape[0], partner.dof)).copy()
        upper = np.broadcast_to(partner.upper, (q.shape[0], partner.dof)).copy()
        lower[:, 0] = upper[:, 0] = rng.uniform(partner.lower[0], partner.upper[0], q.shape[0])
    coarse_seeds = seeds(case1, partner.digit, step)
    kw = dict(sample_is_thumb=sample_is_thumb, partner_lower=lower, partner_upper=upper)
    coarse = search_lateral(q, sample, partner, coarse_seeds, spans, **kw)
    assert not (coarse.proven & ~coarse.possible).any()
    assert_proofs_hold(coarse, q, chains, sample_is_thumb, tol=1e-9)
    if pin:
        got = coarse.partner_q[coarse.proven]
        rows = np.nonzero(coarse.proven)[2]
        assert np.all(got >= lower[rows]) and np.all(got <= upper[rows])
    fine = search_lateral(q, sample, partner, seeds(case1, partner.digit, step / 2), spans,
                          known=coarse, **kw)
    assert not (coarse.proven & ~fine.proven).any()  # refining the seeds loses no proof
    assert not (fine.proven & ~fine.possible).any()
    assert_proofs_hold(fine, q, chains, sample_is_thumb, tol=1e-9)


def test_span_order_progress_and_other_seeds(case1, chains):
    thumb, index = chains["thumb"], chains["index"]
    q = sobol_samples(thumb.lower, thumb.upper, 32, seed=7).angles
    grid = seeds(case1, "index", 45.0)
    calls: list[int] = []
    a = search_lateral(q, thumb, index, grid, SPANS, sample_is_thumb=True, progress=calls.append)
    assert calls[-1] == 32 and calls == sorted(calls)
    b = search_lateral(q, thumb, index, grid, SPANS[::-1], sample_is_thumb=True)
    np.testing.assert_array_equal(a.proven, b.proven[::-1])
    np.testing.assert_array_equal(a.possible, b.possible[::-1])
    # Seeds that are not a product grid cover nothing provably: nothing is excluded.
    c = search_lateral(q, thumb, index, grid[::2], SPANS, sample_is_thumb=True)
    assert c.possible.all() and c.proven.any()


def test_bad_arguments_name_the_option(chains):
    thumb, index = chains["thumb"], chains["index"]
    q = np.zeros((2, thumb.dof))
    grid = np.zeros((1, index.dof))
    with pytest.raises(OptionError, match="samples"):
        search_lateral(np.zeros((2, 3)), thumb, index, grid, SPANS, sample_is_thumb=True)
    with pytest.raises(OptionError, match="spans"):
        search_lateral(q, thumb, index, grid, [-0.1], sample_is_thumb=True)
    with pytest.raises(OptionError, match="partner_lower"):
        search_lateral(q, thumb, index, grid, SPANS, sample_is_thumb=True, partner_lower=np.zeros((3, 3)))
    other = search_lateral(q, thumb, index, grid, SPANS[:2], sample_is_thumb=True)
    with pytest.raises(OptionError, match="known"):
        search_lateral(q, thumb, index, grid, SPANS, sample_is_thumb=True, known=other)
    with pytest.raises(OptionError, match="partner_upper"):
        search_lateral(q, thumb, index, grid, SPANS, sample_is_thumb=True,
                       partner_lower=np.ones((2, 3)), partner_upper=np.zeros((2, 3)))


@settings(max_examples=60, deadline=None)
@given(p0=vec, u=vec, q0=vec, w=vec, thin=st.sampled_from([0.0, 1e-14, 5e-14]))
def test_a_slab_too_thin_never_proves(p0, u, q0, w, thin):
    """``slab_empty`` index segments (x range below ``shrink``) fail ``prove`` at every span."""
    shrink = 1e-13
    t = Segs(np.array([p0]) * 0.1, np.array([u]) * 0.1)
    w_ = np.array([w]) * 0.1
    w_[0, 0] = thin
    i = Segs(np.array([q0]) * 0.1, w_)
    assert slab_empty(i, shrink)[0]
    for d in (0.0, 0.01, 0.05, 0.1, 0.3):
        ok, _ = prove(t, i, np.array([d]), 1e-10, shrink)
        assert not ok[0]


@needs_shared
def test_allegro_unprovable_phalanges_are_skipped_without_loss(monkeypatch):
    """Allegro's index has a segment of zero x width (both ends on the first joint's axis) and
    one of zero length (distal joint and tip coincide): neither can pass ``prove``, so the
    search skips them, and proves what the search that tries them proves."""
    import handpinch.measure.lateral as lat
    from handpinch.load import load_hand

    hand = load_hand(shared("allegro_hand_menagerie/right_hand.xml"))
    thumb, index = chain_model(hand, "thumb"), chain_model(hand, "index")
    spans = hand.span_m(np.array([0.0, 0.2, 0.5]))
    runs = []
    for skip in (True, False):
        if not skip:
            monkeypatch.setattr(lat, "slab_empty", lambda i, shrink: np.zeros(len(i.p0), dtype=bool))
            monkeypatch.setattr(lat, "_provable", lambda *a: True)
        for sample, partner, is_thumb in ((thumb, index, True), (index, thumb, False)):
            q = sobol_samples(sample.lower, sample.upper, 24, seed=5).angles
            grid = seeds(hand, partner.digit, 40.0)
            runs.append(search_lateral(q, sample, partner, grid, spans, sample_is_thumb=is_thumb))
    for a, b in zip(runs[:2], runs[2:], strict=True):
        # The same proofs; the spans it tries are also subdivided, which may exclude more.
        assert np.array_equal(a.proven, b.proven) and not (b.possible & ~a.possible).any()
    # The thumb's samples skip the zero-length phalanx, the index's the zero-width one: never proven.
    assert not runs[0].proven[:, 3].any() and not runs[1].proven[:, 0].any()
    assert runs[0].possible[:, 3].any() and runs[1].possible[:, 0].any()


def _excluding(monkeypatch, depth: int):
    import handpinch.measure.lateral as lat

    monkeypatch.setattr(lat, "_DEPTH", depth)


@pytest.mark.parametrize("sample_is_thumb", [True, False])
def test_subdivision_drops_no_twin_solution_and_no_proof(case1, chains, sample_is_thumb, monkeypatch):
    """The cells of open spans, halved, exclude more, but never a span the fine brute-force twin
    finds a solution for nor one the search proves; the proofs are the same with and without it."""
    sample, partner = pair(chains, sample_is_thumb)
    q = sobol_samples(sample.lower, sample.upper, 32, seed=11).angles
    coarse = seeds(case1, partner.digit, 30.0)
    runs = []
    for depth in (0, 3):
        _excluding(monkeypatch, depth)
        runs.append(search_lateral(q, sample, partner, coarse, SPANS, sample_is_thumb=sample_is_thumb))
    plain, cut = runs
    np.testing.assert_array_equal(plain.proven, cut.proven)
    assert not (cut.possible & ~plain.possible).any()
    dropped = plain.possible & ~cut.possible
    assert dropped.sum() >= 5, dropped.sum()  # the subdivision excludes something
    found, _ = converged_lateral_reference(q, sample, partner, seeds(case1, partner.digit, 15.0), SPANS,
                                           sample_is_thumb=sample_is_thumb)
    assert not (found & ~cut.possible).any()
    assert not (cut.proven & ~cut.possible).any()


def _cell_violations(chains, sample_is_thumb: bool, seed: int, broken: bool = False) -> tuple[int, int]:
    """Cells the per-cell test of the subdivision drops although a partner configuration inside
    (on a 3-point lattice per joint) solves by the brute-force twin, and the solved cells seen."""
    from handpinch.measure import lateral as lat
    from handpinch.measure._lateral_cells import relaxed_keep
    from handpinch.measure._lateral_polygon import segs

    sample, partner = pair(chains, sample_is_thumb)
    thumb, index = chains["thumb"], chains["index"]
    rng = np.random.default_rng(seed)
    q = rng.uniform(sample.lower, sample.upper, (1, sample.dof))
    box = np.concatenate([partner.lower, partner.upper])
    nodes = rng.uniform(partner.lower, partner.upper, (2, partner.dof))
    span = (partner.upper - partner.lower) * rng.uniform(0.02, 0.15)
    frames = [(index.points[k], index.points[k + 1]) for k in range(len(index.points) - 1)]
    problems = lat._problems(partner, frames if sample_is_thumb else [(thumb.distal, thumb.tip)] * len(frames),
                             nodes, box, span / 2, sample_is_thumb, SPANS, 1e-9)
    spos = sample.positions(q, (thumb.distal, thumb.tip) if sample_is_thumb else index.points)
    cells = rng.uniform(partner.lower, partner.upper, (24, partner.dof))
    half = span * rng.uniform(0.1, 1.0, partner.dof)
    offsets = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * partner.dof, indexing="ij")).reshape(partner.dof, -1).T
    bad = seen = 0
    for k, (part, prob) in enumerate(problems):
        rows = segs(spos, *((thumb.distal, thumb.tip) if sample_is_thumb else frames[k]))
        lip = part.lip * (0.0 if broken else 1.0)
        keep = relaxed_keep(prob, rows, part.segs_at, lip, SPANS.size)
        ids = np.repeat(np.arange(SPANS.size), cells.shape[0])  # sample 0 at every span
        kept = keep(ids, np.tile(cells, (SPANS.size, 1)), half).reshape(SPANS.size, -1)
        for c, centre in enumerate(cells):
            inside = np.clip(centre + offsets * half, partner.lower, partner.upper)
            found, _ = converged_lateral_reference(q, sample, partner, inside, SPANS,
                                                   sample_is_thumb=sample_is_thumb)
            solved = found[:, k, 0]
            seen += int(solved.sum())
            bad += int((solved & ~kept[:, c]).sum())
    return bad, seen


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), sample_is_thumb=st.booleans())
def test_the_per_cell_test_keeps_every_cell_holding_a_solution(chains, seed, sample_is_thumb):
    bad, _ = _cell_violations(chains, sample_is_thumb, seed)
    assert bad == 0


def test_a_per_cell_test_without_the_lipschitz_term_is_caught(chains):
    """The check above has teeth: the same test with the cells' motion ignored (rho = 0) drops
    cells that hold a solution."""
    seen = bad = 0
    for seed in range(6):
        for sample_is_thumb in (True, False):
            b, s = _cell_violations(chains, sample_is_thumb, seed, broken=True)
            bad, seen = bad + b, seen + s
    assert seen > 20 and bad > 0
