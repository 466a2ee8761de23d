"""Converged tip pinch: found partners re-checked from positions, the dense twin's proofs found,
the upper bound rigorous, and refining the seed grid never losing a detection."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from handpinch.errors import OptionError
from handpinch.grid import JointGrid
from handpinch.measure import _tip_parts as parts
from handpinch.measure.chain import ChainModel, chain_model
from handpinch.measure.samples import grid_samples, sobol_samples
from handpinch.measure.search import SpanSearch
from handpinch.measure.tip import search_tip
from reference.converged_tip import dense_tip_reference

SPANS = np.round(np.arange(13) * 0.1, 10)
TOL = 1e-9


def seeds(hand, digit: str, step: float) -> np.ndarray:
    return grid_samples(JointGrid.for_digit(hand.digit(digit), step_deg=step)).angles


def setup(hand, sample: str, partner: str, n: int, seed: int = 0):
    a, b = chain_model(hand, sample), chain_model(hand, partner)
    return a, b, sobol_samples(a.lower, a.upper, n, seed=seed, replicates=4).angles


def recheck(result: SpanSearch, q_a: np.ndarray, a: ChainModel, b: ChainModel, thumb: bool,
            lower=None, upper=None) -> None:
    """Every proven (span, sample) re-evaluated from ChainModel.positions: all conditions hold."""
    spans_i, rows = np.nonzero(result.proven)
    q_b = result.partner_q[spans_i, rows]
    assert np.all(np.isfinite(q_b))
    assert np.all(np.isnan(result.partner_q[~result.proven]))
    lo = b.lower if lower is None else lower[rows]
    hi = b.upper if upper is None else upper[rows]
    assert np.all((q_b >= lo) & (q_b <= hi) & (q_b >= b.lower) & (q_b <= b.upper))
    pa = a.positions(q_a[rows], (a.distal, a.tip))
    pb = b.positions(q_b, (b.distal, b.tip))
    va = pa[a.tip] - pa[a.distal]
    vb = pb[b.tip] - pb[b.distal]
    va /= np.linalg.norm(va, axis=1, keepdims=True)
    vb /= np.linalg.norm(vb, axis=1, keepdims=True)
    p_et, p_ef = (pa[a.tip], pb[b.tip]) if thumb else (pb[b.tip], pa[a.tip])
    s = result.spans[spans_i]
    assert np.all(1.0 - np.abs(np.sum(va * vb, axis=1)) > 0)
    assert np.all(np.abs(np.linalg.norm(p_et - p_ef, axis=1) - s) <= TOL)
    touching = s == 0
    assert np.all((p_et[:, 1] >= p_ef[:, 1])[~touching])
    assert np.all((p_ef[:, 2] >= p_et[:, 2])[~touching])
    assert not np.any(result.proven & ~result.possible)


@pytest.mark.parametrize("sample, partner", [("thumb", "index"), ("middle", "thumb")])
def test_found_partners_pass_every_condition(case4, sample, partner):
    a, b, q = setup(case4, sample, partner, 128)
    result = search_tip(q, a, b, seeds(case4, partner, 30), SPANS, sample_is_thumb=sample == "thumb",
                        contact_tol=TOL)
    assert result.proven.shape == result.possible.shape == (SPANS.size, 128)
    assert result.partner_q.shape == (SPANS.size, 128, b.dof)
    # Something is found at the middle spans and something is excluded at the ends, or the
    # test would prove nothing.
    assert result.proven[3:8].mean() > 0.5
    assert not result.possible[-1].all() or not result.possible[0].all()
    recheck(result, q, a, b, sample == "thumb")


@pytest.mark.parametrize("case, sample, partner, dense_step",
                         [("case4", "thumb", "index", 6.0), ("case1", "index", "thumb", 10.0)])
def test_every_dense_twin_proof_is_found_from_a_coarse_grid(paper_hands, case, sample, partner,
                                                            dense_step):
    hand = paper_hands[case]
    a, b, q = setup(hand, sample, partner, 64, seed=3)
    thumb = sample == "thumb"
    twin = dense_tip_reference(q, a, b, JointGrid.for_digit(hand.digit(partner), step_deg=dense_step),
                               SPANS, sample_is_thumb=thumb)
    fast = search_tip(q, a, b, seeds(hand, partner, 30), SPANS, sample_is_thumb=thumb, contact_tol=TOL)
    assert twin.sum() > 100  # the twin proves plenty, so the containment below has teeth
    # The twin's margin keeps its proofs away from the edges of the shell, where a coarse grid
    # and a solver could miss a sliver; no band beyond that margin is needed.
    missed = twin & ~fast.proven
    assert not missed.any(), f"missed {np.argwhere(missed)[:5].tolist()}"
    assert not np.any(twin & ~fast.possible)
    recheck(fast, q, a, b, thumb)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), pin=st.integers(0, 3), width=st.floats(0.0, 1.0))
def test_partner_stays_inside_per_row_bounds(case4, seed, pin, width):
    a, b, q = setup(case4, "thumb", "index", 24, seed=seed)
    rng = np.random.default_rng(seed)
    centre = b.lower + rng.random((24, b.dof)) * (b.upper - b.lower)
    half = np.full(b.dof, np.inf)
    half[pin] = width * (b.upper[pin] - b.lower[pin]) / 2
    lower = np.clip(centre - half, b.lower, b.upper)
    upper = np.clip(centre + half, b.lower, b.upper)
    result = search_tip(q, a, b, seeds(case4, "index", 30), SPANS, sample_is_thumb=True,
                        contact_tol=TOL, partner_lower=lower, partner_upper=upper)
    recheck(result, q, a, b, True, lower, upper)
    free = search_tip(q, a, b, seeds(case4, "index", 30), SPANS, sample_is_thumb=True, contact_tol=TOL)
    # Bounds can only take partners away: never more proven, never more possible.
    assert not np.any(result.proven & ~free.possible)
    assert not np.any(result.possible & ~free.possible)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), sample=st.sampled_from(["thumb", "ring"]))
def test_a_finer_seed_grid_keeps_every_detection(case4, seed, sample):
    partner = "index" if sample == "thumb" else "thumb"
    a, b, q = setup(case4, sample, partner, 64, seed=seed)
    thumb = sample == "thumb"
    coarse = search_tip(q, a, b, seeds(case4, partner, 30), SPANS, sample_is_thumb=thumb,
                        contact_tol=TOL)
    fine = search_tip(q, a, b, seeds(case4, partner, 15), SPANS, sample_is_thumb=thumb,
                      contact_tol=TOL)
    # Alone, the finer search may miss a sliver the coarser one hit: at most 2 of 64 per span.
    assert np.all(fine.proven.sum(axis=1) >= coarse.proven.sum(axis=1) - 2)
    # Given the coarser partners as hints it keeps every one of them (strictly).
    hinted = search_tip(q, a, b, seeds(case4, partner, 15), SPANS, sample_is_thumb=thumb,
                        contact_tol=TOL, hint_q=coarse.partner_q)
    assert not np.any(coarse.proven & ~hinted.proven)
    assert np.all(hinted.proven >= fine.proven)
    recheck(hinted, q, a, b, thumb)


@pytest.mark.parametrize("sample, partner", [("thumb", "ring"), ("little", "thumb")])
def test_a_random_partner_in_posture_makes_its_own_span_possible(case4, sample, partner):
    """Give each sample the span of a random partner configuration in posture: an exact pinch
    exists there, so the upper bound may not exclude it (and the search should find one)."""
    a, b, q = setup(case4, sample, partner, 32, seed=7)
    thumb = sample == "thumb"
    rng = np.random.default_rng(2)
    q_b = b.lower + rng.random((4000, b.dof)) * (b.upper - b.lower)
    pb = b.positions(q_b, (b.distal, b.tip))
    pa = a.positions(q, (a.distal, a.tip))
    spans = np.empty(32)
    for n in range(32):
        p_et, p_ef = (pa[a.tip][n], pb[b.tip]) if thumb else (pb[b.tip], pa[a.tip][n])
        ok = np.flatnonzero((p_et[..., 1] >= p_ef[..., 1]) & (p_ef[..., 2] >= p_et[..., 2]))
        assert ok.size, "no posture among 4000 random partners"
        spans[n] = np.linalg.norm(pa[a.tip][n] - pb[b.tip][ok[0]])
    result = search_tip(q, a, b, seeds(case4, partner, 30), spans, sample_is_thumb=thumb,
                        contact_tol=TOL)
    own = np.arange(32)
    assert result.possible[own, own].all()
    assert result.proven[own, own].mean() >= 0.9
    recheck(result, q, a, b, thumb)


def test_span_zero_a_finger_reaches_its_own_tips(case4):
    finger = chain_model(case4, "middle")
    q = sobol_samples(finger.lower, finger.upper, 128, seed=5, replicates=4).angles
    target = finger.positions(q, (finger.tip,))[finger.tip]
    grid = parts.partner_grid(finger, seeds(case4, "middle", 30))
    lo = np.broadcast_to(finger.lower, q.shape)
    hi = np.broadcast_to(finger.upper, q.shape)
    found, dist = parts.touch(target, finger, grid, cKDTree(grid.tip), lo, hi, 4, TOL)
    assert np.all(dist < TOL)
    again = finger.positions(found, (finger.tip,))[finger.tip]
    assert np.all(np.linalg.norm(again - target, axis=1) < TOL)
    assert np.all((found >= finger.lower) & (found <= finger.upper))


def test_spans_in_any_order_and_progress(case4):
    a, b, q = setup(case4, "thumb", "index", 32)
    grid = seeds(case4, "index", 30)
    done: list[int] = []
    ordered = search_tip(q, a, b, grid, SPANS, sample_is_thumb=True, contact_tol=TOL,
                         progress=done.append)
    perm = np.random.default_rng(0).permutation(SPANS.size)
    shuffled = search_tip(q, a, b, grid, SPANS[perm], sample_is_thumb=True, contact_tol=TOL)
    np.testing.assert_array_equal(shuffled.proven, ordered.proven[perm])
    np.testing.assert_array_equal(shuffled.possible, ordered.possible[perm])
    np.testing.assert_array_equal(shuffled.spans, SPANS[perm])
    assert done[-1] == 32


def test_bad_arguments_name_the_option(case4):
    a, b, q = setup(case4, "thumb", "index", 8)
    grid = seeds(case4, "index", 30)
    with pytest.raises(OptionError, match="spans"):
        search_tip(q, a, b, grid, np.array([-0.1]), sample_is_thumb=True, contact_tol=TOL)
    with pytest.raises(OptionError, match="contact_tol"):
        search_tip(q, a, b, grid, SPANS, sample_is_thumb=True, contact_tol=0.0)
    with pytest.raises(OptionError, match="seed_q"):
        search_tip(q, a, b, grid[:-1], SPANS, sample_is_thumb=True, contact_tol=TOL)
    with pytest.raises(OptionError, match="partner_lower"):
        search_tip(q, a, b, grid, SPANS, sample_is_thumb=True, contact_tol=TOL,
                   partner_lower=np.zeros((3, b.dof)))
    with pytest.raises(OptionError, match="hint_q"):
        search_tip(q, a, b, grid, SPANS, sample_is_thumb=True, contact_tol=TOL,
                   hint_q=np.zeros((2, 8, b.dof)))
    empty = search_tip(q[:0], a, b, grid, SPANS, sample_is_thumb=True, contact_tol=TOL)
    assert empty.proven.shape == (SPANS.size, 0) and empty.partner_q.shape == (SPANS.size, 0, b.dof)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), pair=st.sampled_from([("thumb", "index"), ("middle", "thumb")]),
       step=st.sampled_from([15.0, 20.0]))
def test_the_block_screen_excludes_exactly_what_every_node_excludes(case4, monkeypatch, seed, pair,
                                                                   step):
    """The upper bound screened by blocks is the one of screening every fine node, to the bit,
    and the proofs found from the coarse seeds still pass every check."""
    import handpinch.measure.tip as tip

    sample, partner = pair
    a, b, q = setup(case4, sample, partner, 48, seed=seed)
    grid = seeds(case4, partner, step)
    assert grid.shape[0] >= tip._TILED  # the block screen runs
    thumb = sample == "thumb"
    monkeypatch.setattr(tip, "_DEPTH", 0)  # the screen alone (the cell exclusion is tested apart)
    blocks = search_tip(q, a, b, grid, SPANS, sample_is_thumb=thumb, contact_tol=TOL)
    with monkeypatch.context() as m:
        m.setattr(tip, "_TILED", grid.shape[0] + 1)
        every = search_tip(q, a, b, grid, SPANS, sample_is_thumb=thumb, contact_tol=TOL)
    np.testing.assert_array_equal(blocks.possible, every.possible)
    assert np.all(blocks.proven.sum(axis=1) >= every.proven.sum(axis=1) - 2)
    recheck(blocks, q, a, b, thumb)


def test_blocks_partition_the_grid_within_their_radius(case4):
    b = chain_model(case4, "index")
    grid = parts.partner_grid(b, seeds(case4, "index", 20))
    tl = parts.tiles(b, grid)
    # Every fine node is in exactly one block (a block repeats its first node at an odd end).
    owners = [np.unique(row) for row in tl.members]
    np.testing.assert_array_equal(np.sort(np.concatenate(owners)), np.arange(grid.q.shape[0]))
    np.testing.assert_array_equal(tl.coarse.tip[tl.rep], grid.tip[tl.members[:, 0]])
    gap = np.linalg.norm(grid.tip[tl.members] - tl.coarse.tip[tl.rep][:, None], axis=2)
    assert np.all(gap <= tl.radius[:, None])
    # The coarse grid keeps the ends of every joint's range, so its edges span the fine box.
    assert np.array_equal(tl.coarse.q.min(axis=0), grid.q.min(axis=0))
    assert np.array_equal(tl.coarse.q.max(axis=0), grid.q.max(axis=0))


def test_a_partner_without_a_distal_direction_is_only_screened(case4, monkeypatch):
    """A zero-length distal segment has no direction, so the non-parallel test fails everywhere:
    nothing is proven, and the upper bound is the screen's: that of the full search without the
    cell exclusion (which saves solver starts, and there are none to save), and never below the
    full search's with it."""
    import handpinch.measure.tip as tip

    a, b, q = setup(case4, "thumb", "index", 32, seed=4)
    flat = dataclasses.replace(b, tip=b.distal)
    assert flat.rigid_distal_length() == 0.0 and b.rigid_distal_length() > 0
    grid = seeds(case4, "index", 20)
    quick = search_tip(q, a, flat, grid, SPANS, sample_is_thumb=True, contact_tol=TOL)
    with monkeypatch.context() as m:
        m.setattr(type(flat), "rigid_distal_length", lambda self: None)
        excluding = search_tip(q, a, flat, grid, SPANS, sample_is_thumb=True, contact_tol=TOL)
        m.setattr(tip, "_DEPTH", 0)
        full = search_tip(q, a, flat, grid, SPANS, sample_is_thumb=True, contact_tol=TOL)
    assert not quick.proven.any() and not full.proven.any()
    assert quick.possible.any()
    np.testing.assert_array_equal(quick.possible, full.possible)
    assert not np.any(excluding.possible & ~quick.possible)


def own_spans(a, b, q, thumb, rng, tries=4000):
    """Each sample's span to a random partner configuration in posture, half of them the one
    nearest the posture's boundary: an exact pinch exists at that span."""
    q_b = b.lower + rng.random((tries, b.dof)) * (b.upper - b.lower)
    pb = b.positions(q_b, (b.tip,))[b.tip]
    pa = a.positions(q, (a.tip,))[a.tip]
    spans = np.empty(q.shape[0])
    for n in range(q.shape[0]):
        p_et, p_ef = (pa[n], pb) if thumb else (pb, pa[n])
        ok = np.flatnonzero((p_et[..., 1] >= p_ef[..., 1]) & (p_ef[..., 2] >= p_et[..., 2]))
        assert ok.size, "no posture among the random partners"
        margin = np.minimum(p_et[..., 1] - p_ef[..., 1], p_ef[..., 2] - p_et[..., 2])[ok]
        pick = ok[np.argmin(margin)] if n % 2 else ok[rng.integers(ok.size)]
        spans[n] = np.linalg.norm(pa[n] - pb[pick])
    return spans


def excluded_solutions(hand, sample, partner, seed, step, depth):
    """How many (sample, own span) pairs holding an exact pinch the cell exclusion drops, out of
    how many it refined (every pair is refined: no block or cell limit)."""
    from handpinch.detect.geometry import unit_directions
    from handpinch.measure import _tip_screen as screen

    a, b, q = setup(hand, sample, partner, 24, seed=seed)
    thumb = sample == "thumb"
    spans = own_spans(a, b, q, thumb, np.random.default_rng(seed))
    order = np.argsort(spans)
    pos = a.positions(q, (a.distal, a.tip))
    pb = parts.Problem(b, pos[a.tip], unit_directions(pos[a.distal], pos[a.tip]), 1.0 if thumb else -1.0,
                       np.broadcast_to(b.lower, (24, b.dof)), np.broadcast_to(b.upper, (24, b.dof)), TOL)
    grid = parts.partner_grid(b, seeds(hand, partner, step))
    tl = parts.tiles(b, grid) if grid.q.shape[0] >= 64 else None
    rows = np.arange(24)
    si = np.empty(24, dtype=np.int64)
    si[order] = np.arange(24)
    still = screen.exclude(pb, grid, tl, rows, parts.Spans.make(spans[order]), rows, si, False,
                           depth=depth, cap=2**20, most=10**9, cells=10**9)
    return int((~still).sum())


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), pair=st.sampled_from([("thumb", "index"), ("ring", "thumb")]),
       step=st.sampled_from([30.0, 40.0]), depth=st.integers(1, 2))
def test_the_cell_exclusion_keeps_every_pair_that_holds_a_pinch(case4, seed, pair, step, depth):
    """Spans set to each sample's distance to a random partner in posture: a pinch exists there,
    so halving the kept cells may never exclude it."""
    assert excluded_solutions(case4, *pair, seed, step, depth) == 0


@pytest.mark.parametrize("broken", ["no radius", "shell not relaxed", "posture reversed"])
def test_a_broken_cell_test_drops_pairs_that_hold_a_pinch(case4, monkeypatch, broken):
    """The test above has teeth: a cell test that forgets the Lipschitz radius, or applies it to
    the posture only, or tests the posture of the wrong digit, excludes pairs holding a pinch."""
    from handpinch.measure import _tip_screen as screen

    real = screen.cell_test

    def cell_test(pb, rows, spans, scale, lipschitz, first=None):
        if broken == "no radius":
            return real(pb, rows, spans, scale, 0.0 * lipschitz, first)
        if broken == "posture reversed":
            return real(dataclasses.replace(pb, sign=-pb.sign), rows, spans, scale, lipschitz, first)
        keep = real(pb, rows, spans, scale, lipschitz, first)

        def on_shell(pair, centres, half):
            part = pb.partner
            tip = part.positions(np.clip(centres, part.lower, part.upper), (part.tip,))[part.tip]
            d = np.linalg.norm(tip - pb.tip[rows[pair]], axis=1)
            return keep(pair, centres, half) & (np.abs(d - spans[pair]) <= pb.tol)

        return on_shell

    monkeypatch.setattr(screen, "cell_test", cell_test)
    assert sum(excluded_solutions(case4, "thumb", "index", seed, 30.0, 2) for seed in range(3)) > 0


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), pair=st.sampled_from([("thumb", "index"), ("middle", "thumb")]))
def test_the_cell_exclusion_only_tightens_the_upper_bound(case4, monkeypatch, seed, pair):
    """With the exclusion, every proof of the search without it is made (the pairs it excludes
    hold no partner for a solver to find), every pair a dense grid edge proves stays possible,
    and the upper bound only falls."""
    import handpinch.measure.tip as tip

    sample, partner = pair
    thumb = sample == "thumb"
    a, b, q = setup(case4, sample, partner, 48, seed=seed)
    grid = seeds(case4, partner, 30)
    on = search_tip(q, a, b, grid, SPANS, sample_is_thumb=thumb, contact_tol=TOL)
    with monkeypatch.context() as m:
        m.setattr(tip, "_DEPTH", 0)
        off = search_tip(q, a, b, grid, SPANS, sample_is_thumb=thumb, contact_tol=TOL)
    np.testing.assert_array_equal(on.proven, off.proven)
    assert not np.any(on.possible & ~off.possible)
    if thumb:  # the index's Res-30 grid leaves the exclusion about a tenth of the possible pairs
        assert on.possible.sum() < off.possible.sum()
    twin = dense_tip_reference(q, a, b, JointGrid.for_digit(case4.digit(partner), step_deg=10.0), SPANS,
                               sample_is_thumb=thumb)
    assert twin.any()
    assert not np.any(twin & ~on.possible)
    recheck(on, q, a, b, thumb)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(0, 30), m=st.integers(0, 40),
       kind=st.sampled_from(["shared", "own", "one"]), sign=st.sampled_from([1.0, -1.0]))
def test_compiled_gaps_equal_the_numpy_gaps(seed, n, m, kind, sign):
    """Tip distances and posture violations, compiled and in numpy, for tips shared by every
    sample, a row of tips per sample, and one tip per sample (``tips[:, None]``)."""
    from handpinch.measure._tip_screen import gaps
    from reference.tip_screen import gaps as reference

    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 3))
    tips = {"shared": rng.normal(size=(m, 3)), "own": rng.normal(size=(n, m, 3)),
            "one": rng.normal(size=(n, 3))[:, None, :]}[kind]
    got, want = gaps(a, tips, sign), reference(a, tips, sign)
    for x, y in zip(got, want, strict=True):
        assert x.shape == y.shape and np.array_equal(x, y)


def test_search_is_the_same_with_the_numpy_screen(case4, monkeypatch):
    from handpinch.measure import _tip_screen, tip
    from handpinch.measure.samples import sobol_samples
    from reference.tip_screen import bracket as reference_bracket
    from reference.tip_screen import gaps as reference
    from reference.tip_screen import possible_tiled as reference_tiled
    from reference.tip_screen import solver_starts as reference_starts
    from reference.tip_screen import span_counts as reference_counts

    thumb, index = chain_model(case4, "thumb"), chain_model(case4, "index")
    q = sobol_samples(thumb.lower, thumb.upper, 64, seed=3).angles
    nodes = seeds(case4, "index", 15.0)
    spans = case4.span_m(np.round(np.arange(11) * 0.1, 10))

    def run():
        return tip.search_tip(q, thumb, index, nodes, spans, sample_is_thumb=True, contact_tol=case4.span_m(1e-9))

    fast = run()
    for module in (_tip_screen, tip):
        monkeypatch.setattr(module, "gaps", reference)
        monkeypatch.setattr(module, "span_counts", reference_counts)
    monkeypatch.setattr(tip, "possible_tiled", reference_tiled)
    monkeypatch.setattr(tip, "bracket", reference_bracket)
    monkeypatch.setattr(tip, "solver_starts", reference_starts)
    slow = run()
    assert fast.proven.any()
    for name in ("proven", "possible", "partner_q"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name), equal_nan=True), name


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 12), m=st.integers(0, 30),
       spans=st.sampled_from([np.round(np.arange(11) * 0.1, 10), np.array([0.0, 0.05, 0.3, 0.31]),
                              np.array([0.2])]),
       per_entry=st.booleans(), counts=st.booleans())
def test_compiled_span_counts_equal_the_numpy_ones(seed, n, m, spans, per_entry, counts):
    """The spans each node covers, counted per sample, compiled and in numpy: evenly spaced spans
    and not, one entry per sample or entries assigned to rows, distances on and off the spans."""
    from handpinch.measure._tip_parts import Spans
    from handpinch.measure._tip_screen import span_counts
    from reference.tip_screen import span_counts as reference

    rng = np.random.default_rng(seed)
    ss = Spans.make(spans)
    entries = 2 * n if per_entry else n
    d = rng.random((entries, m)) * 1.4
    d[:, ::3] = rng.choice(spans, size=d[:, ::3].shape)  # right on a span
    reach = rng.random((entries, 1)) * 0.05
    reach[::2] = 0.0  # the span's own slack only: a distance on a span sits at a boundary
    mask = rng.random((entries, m)) < 0.7
    row = rng.integers(0, n, entries) if per_entry else None
    got, want = span_counts(ss, d, reach, mask, row, n, counts), reference(ss, d, reach, mask, row, n, counts)
    assert got.shape == want.shape == (n, ss.size) and np.array_equal(got, want)


def _tiled(case4, seed, pair, step, spans, reach):
    """``possible_tiled``, compiled and in numpy, on samples of ``pair[0]`` against the tiles of
    ``pair[1]``'s grid, each row's reach ``reach`` HL times a random factor in [0.5, 1.5)."""
    from handpinch.measure._tip_screen import gaps, possible_tiled
    from reference.tip_screen import possible_tiled as reference

    a_chain, b_chain = chain_model(case4, pair[0]), chain_model(case4, pair[1])
    rng = np.random.default_rng(seed)
    q = sobol_samples(a_chain.lower, a_chain.upper, 16, seed=seed % 1000).angles
    tips = a_chain.positions(q, (a_chain.tip,))[a_chain.tip]
    grid = parts.partner_grid(b_chain, seeds(case4, pair[1], step))
    tl = parts.tiles(b_chain, grid)
    ss = parts.Spans.make(case4.span_m(spans))
    sign = 1.0 if pair[0] == "thumb" else -1.0
    d, viol = gaps(tips, tl.coarse.tip, sign)
    per_row = case4.span_m(reach) * (0.5 + rng.random((16, 1)))
    eps = 1e-12 * (1.0 + rng.random((16, 1)))
    args = (tips, d[:, tl.rep], viol[:, tl.rep], per_row, eps, sign, grid, tl, ss)
    return possible_tiled(*args), reference(*args)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), pair=st.sampled_from([("thumb", "index"), ("ring", "thumb")]),
       step=st.sampled_from([15.0, 30.0]), spans=st.sampled_from([np.round(np.arange(13) * 0.1, 10),
                                                                 np.array([0.05, 0.3, 0.31, 0.9])]),
       reach=st.sampled_from([1e-3, 0.01, 0.05]))
def test_compiled_tiled_bound_equals_the_numpy_one(case4, seed, pair, step, spans, reach):
    """The tiled upper bound with its blocks screened compiled, and in numpy: evenly spaced spans
    and not, reaches from a hundredth to half of a span step."""
    got, want = _tiled(case4, seed, pair, step, spans, reach)
    for x, y in zip(got, want, strict=True):
        assert np.array_equal(x, y)


def test_the_tiled_bounds_blocks_add_spans(case4):
    """Not vacuous: screening the blocks node by node makes possible spans that no block's first
    node covers."""
    (poss, reps), _ = _tiled(case4, 1, ("thumb", "index"), 15.0, np.round(np.arange(13) * 0.1, 10), 1e-3)
    assert (poss & (reps == 0)).sum() >= 10


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shape=st.lists(st.integers(1, 5), min_size=0, max_size=4),
       n=st.integers(1, 6), spans=st.sampled_from([np.round(np.arange(11) * 0.1, 10),
                                                    np.array([0.0, 0.05, 0.3, 0.31]), np.array([0.4])]),
       posture=st.floats(0.1, 1.0))
def test_compiled_bracketing_edges_equal_the_numpy_ones(seed, shape, n, spans, posture):
    """The bracketing edges of a chunk, compiled and in numpy, on random distances (some right on a
    span) over grids of any shape: the same two edges for every (sample, span), ties included."""
    from types import SimpleNamespace

    from handpinch.measure._tip_screen import bracket
    from reference.tip_screen import bracket as reference

    rng = np.random.default_rng(seed)
    m = int(np.prod(shape))
    ss = parts.Spans.make(spans)
    d = rng.random((n, m)) * 1.2
    d[:, ::4] = rng.choice(spans, size=d[:, ::4].shape)
    ok = rng.random((n, m)) < posture
    poss = rng.random((n, spans.size)) < 0.8
    grid = SimpleNamespace(shape=tuple(shape))
    got, want = bracket(d, ok, poss, grid, ss), reference(d, ok, poss, grid, ss)
    for x, y in zip(got, want, strict=True):
        assert np.array_equal(x, y)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 300), most=st.sampled_from([0, 3, 16, 256]),
       rounded=st.booleans())
def test_ball_counts_are_exact_up_to_the_cap(seed, m, most, rounded):
    """The shells' node counts, found from the nearest nodes: equal to scipy's ball counts where
    those are at most ``most``, above ``most`` elsewhere; radii equal to a node's distance too."""
    from handpinch.measure._tip_screen import _ball_counts

    rng = np.random.default_rng(seed)
    nodes = rng.normal(size=(m, 3))
    if rounded:
        nodes = np.round(nodes, 1)
    tree = cKDTree(nodes)
    centre = rng.normal(size=(10, 3))
    at = rng.integers(0, 10, 40)  # several radii per centre
    radius = rng.random(40) * 3.0
    radius[::3] = np.linalg.norm(nodes[rng.integers(0, m, radius[::3].size)] - centre[at[::3]], axis=1)
    want = tree.query_ball_point(centre[at], radius, return_length=True)
    got = _ball_counts(tree, centre, radius, most, at)
    assert np.array_equal(np.minimum(got, most + 1), np.minimum(want, most + 1))


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shape=st.lists(st.integers(1, 20), min_size=0, max_size=3),
       n=st.integers(1, 6), seeds=st.integers(1, 5), ties=st.booleans())
def test_compiled_solver_starts_equal_the_numpy_ones(seed, shape, n, seeds, ties):
    """The solver starts of a chunk, compiled and in numpy, over grids of any shape, with slabs
    whose residuals tie (the lower slab first in both) or not."""
    from types import SimpleNamespace

    from handpinch.measure._tip_screen import solver_starts
    from reference.tip_screen import solver_starts as reference

    rng = np.random.default_rng(seed)
    m = int(np.prod(shape))
    spans = np.array([0.0, 0.2, 0.5, 0.9])
    d = rng.random((n, m)) * 1.2
    viol = rng.normal(size=(n, m)) * 0.1
    if ties:
        d, viol = np.round(d, 1), np.round(viol, 1)
    poss, bracketed = rng.random((n, 4)) < 0.8, rng.random((n, 4)) < 0.3
    grid = SimpleNamespace(shape=tuple(shape), q=rng.normal(size=(m, max(len(shape), 1))))
    limit = float(rng.choice([0.0, 0.1, 1.0]))
    got = solver_starts(d, viol, grid, spans, poss, bracketed, seeds, limit)
    want = reference(d, viol, grid, spans, poss, bracketed, seeds, limit)
    for x, y in zip(got, want, strict=True):
        assert x.shape == y.shape and np.array_equal(x, y)
