"""The converged measure's compiled kernels against their numpy twins, in one run.

Each line times the compiled path and its numpy definition (``tests/reference``) on the same
input, checks that they agree bit for bit, and prints both with their ratio:

    kernel: chain walk (case4 index, 256 rows, Jacobians): numpy 140.2 us, compiled 28.1 us, 4.99x

Then whole converged searches (Case 1, thumb samples against the index) with the compiled parts
and with every numpy twin swapped in; and Case 4's lateral search at Res 1, by the index's own
grid samples against the thumb's grid (the searches ``handpinch evaluate case4 --samples grid`` runs), with the
lateral screen's tree of partner segments and each distinct segment searched once, against the
search without either, and with the tree walked on every node chunk instead of only when a
row's open spans changed (``search:`` lines, same arrays). Peak memory is the process's maximum
RSS.

    python benchmarks/bench_kernels.py [--repeat N]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT / "tests")]

import handpinch  # noqa: E402
from handpinch.grid import JointGrid  # noqa: E402
from handpinch.measure import _lateral_search, _tip_parts, _tip_screen, alignment, lateral, tip  # noqa: E402
from handpinch.measure._tip_parts import Spans  # noqa: E402
from handpinch.measure.chain import ChainModel, chain_model  # noqa: E402
from handpinch.measure.samples import grid_samples, sobol_samples  # noqa: E402
from handpinch.measure.solve import box_least_squares  # noqa: E402
from reference import chain_walk, lateral_node_pass, lateral_residual, least_squares, tip_screen  # noqa: E402


def _best(fn, repeat: int) -> float:
    fn()  # compiles or loads the kernel, warms the caches
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _line(name: str, numpy_s: float, compiled_s: float) -> None:
    unit, scale = ("us", 1e6) if numpy_s < 1e-2 else ("ms", 1e3) if numpy_s < 10 else ("s", 1.0)
    print(f"kernel: {name}: numpy {numpy_s * scale:.1f} {unit}, compiled {compiled_s * scale:.1f} {unit}, "
          f"{numpy_s / compiled_s:.2f}x", flush=True)


def _same(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        if isinstance(x, dict):
            assert all(np.array_equal(x[k], y[k], equal_nan=True) for k in x)
        else:
            assert np.array_equal(x, y, equal_nan=True)


def bench_walk(case4, repeat: int) -> None:
    m = chain_model(case4, "index")
    q = sobol_samples(m.lower, m.upper, 256, seed=1).angles
    frames = (m.points[-2], m.points[-1])
    _same(m.jacobians(q, frames), chain_walk.walk(m, q, frames, True))
    _line("chain walk (case4 index, 256 rows, two frames, Jacobians)",
          _best(lambda: chain_walk.walk(m, q, frames, True), repeat), _best(lambda: m.jacobians(q, frames), repeat))


def bench_solve(case4, repeat: int) -> None:
    m = chain_model(case4, "index")
    rng = np.random.default_rng(2)
    goal = m.positions(m.lower + rng.random((2000, m.dof)) * (m.upper - m.lower), (m.tip,))[m.tip]
    q0 = m.lower + rng.random((2000, m.dof)) * (m.upper - m.lower)

    def fun(q, rows):
        pos, jac = m.jacobians(q, (m.tip,))
        return pos[m.tip] - goal[rows], jac[m.tip]

    tol = 1e-9 * case4.hand_length
    a = box_least_squares(fun, q0, m.lower, m.upper, tol=tol)
    b = least_squares.box_least_squares(fun, q0, m.lower, m.upper, tol=tol)
    _same((a.q, a.cost, a.iterations), (b.q, b.cost, b.iterations))
    _line("least squares (2,000 tip-reaching problems, case4 index, compiled walk in both)",
          _best(lambda: least_squares.box_least_squares(fun, q0, m.lower, m.upper, tol=tol), repeat),
          _best(lambda: box_least_squares(fun, q0, m.lower, m.upper, tol=tol), repeat))


def bench_tip_screen(repeat: int) -> None:
    rng = np.random.default_rng(3)
    a, tips = rng.normal(size=(64, 3)), rng.normal(size=(4096, 3))
    _same(_tip_screen.gaps(a, tips, 1.0), tip_screen.gaps(a, tips, 1.0))
    _line("tip gaps (64 samples x 4,096 nodes)", _best(lambda: tip_screen.gaps(a, tips, 1.0), repeat),
          _best(lambda: _tip_screen.gaps(a, tips, 1.0), repeat))
    ss = Spans.make(np.round(np.arange(13) * 0.1, 10))
    d, reach = rng.random((64, 4096)) * 1.3, np.full((64, 1), 0.02)
    mask = rng.random((64, 4096)) < 0.5

    def run(f):
        return f(ss, d, reach, mask, None, 64, True)

    _same([run(_tip_screen.span_counts)], [run(tip_screen.span_counts)])
    _line("tip span counts (64 samples x 4,096 nodes, 13 spans)", _best(lambda: run(tip_screen.span_counts), repeat),
          _best(lambda: run(_tip_screen.span_counts), repeat))


def bench_tip_bound(case4, repeat: int) -> None:
    """The tiled upper bound and the bracketing edges of a chunk of Case 4 thumb samples against
    the index grid at Res 1, as ``tip._screen`` calls them."""
    thumb, index = chain_model(case4, "thumb"), chain_model(case4, "index")
    q = sobol_samples(thumb.lower, thumb.upper, 64, seed=4).angles
    tips = thumb.positions(q, (thumb.tip,))[thumb.tip]
    grid = _tip_parts.partner_grid(index, grid_samples(JointGrid.for_digit(case4.digit("index"))).angles)
    tl = _tip_parts.tiles(index, grid)
    ss = Spans.make(case4.span_m(np.round(np.arange(13) * 0.1, 10)))
    d, viol = _tip_screen.gaps(tips, tl.coarse.tip, 1.0)
    reach = np.full((64, 1), grid.rho + case4.span_m(1e-9))
    eps = np.full((64, 1), 1e-12)
    args = (tips, d[:, tl.rep], viol[:, tl.rep], reach, eps, 1.0, grid, tl, ss)
    _same(_tip_screen.possible_tiled(*args), tip_screen.possible_tiled(*args))
    _line(f"tip tiled bound (64 samples x {tl.rep.size:,} blocks of {tl.members.shape[1]})",
          _best(lambda: tip_screen.possible_tiled(*args), repeat), _best(lambda: _tip_screen.possible_tiled(*args), repeat))
    poss = _tip_screen.possible_tiled(*args)[0]
    edges = (d, viol <= 0, poss, tl.coarse, ss)
    _same(_tip_screen.bracket(*edges), tip_screen.bracket(*edges))
    _line(f"tip bracketing edges (64 samples x {d.shape[1]:,} nodes)", _best(lambda: tip_screen.bracket(*edges), repeat),
          _best(lambda: _tip_screen.bracket(*edges), repeat))


def bench_lateral_pruning(case4, repeat: int) -> None:
    """Case 4's lateral search from the index's grid samples (every 8th) against the thumb's grid:
    with the screen's tree and the segments searched once, and without either; and with the
    tree, each row walking it on every node chunk rather than when its open spans changed."""
    thumb, index = chain_model(case4, "thumb"), chain_model(case4, "index")
    q = grid_samples(JointGrid.for_digit(case4.digit("index"))).angles[::8]
    nodes = grid_samples(JointGrid.for_digit(case4.digit("thumb"))).angles
    spans = case4.span_m(np.round(np.arange(11) * 0.1, 10))

    def run():
        return lateral.search_lateral(q, index, thumb, nodes, spans, sample_is_thumb=False)

    fast = run()
    pruned = _best(run, repeat)
    saved = _lateral_search.TREE_MIN, lateral._once, _lateral_search._WALKS
    try:
        _lateral_search._WALKS = 0
        again = run()
        walking = _best(run, repeat)
        _lateral_search.TREE_MIN = 2**62
        lateral._once = lambda segs: (np.arange(segs.p0.shape[0]),) * 2
        slow = run()
        for other in (again, slow):
            _same((fast.proven, fast.possible, fast.partner_q), (other.proven, other.possible, other.partner_q))
        every = _best(run, repeat)
    finally:
        _lateral_search.TREE_MIN, lateral._once, _lateral_search._WALKS = saved
    head = f"search: lateral case4 ({q.shape[0]:,} index grid samples x {nodes.shape[0]:,} thumb nodes): "
    print(f"{head}every pair screened and every sample searched {every:.2f} s, pruned by the tree and "
          f"segments searched once {pruned:.2f} s, {every / pruned:.2f}x", flush=True)
    print(f"{head}the tree walked on every node chunk {walking:.2f} s, again only when a row's open "
          f"spans changed {pruned:.2f} s, {walking / pruned:.2f}x", flush=True)


def _searches(case1):
    thumb, index = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(thumb.lower, thumb.upper, 256, seed=11).angles
    nodes = grid_samples(JointGrid.for_digit(case1.digit("index"), step_deg=20.0)).angles
    spans = case1.span_m(np.round(np.arange(11) * 0.1, 10))
    return {
        "lateral": lambda: lateral.search_lateral(q, thumb, index, nodes, spans, sample_is_thumb=True),
        "tip": lambda: tip.search_tip(q, thumb, index, nodes, spans, sample_is_thumb=True,
                                      contact_tol=case1.span_m(1e-9)),
        "alignment": lambda: alignment.search_alignment(q, thumb, index, nodes, angle_tol=1e-6),
    }


#: Where each search reads the compiled parts, and the numpy twin of each.
_TWINS = [
    (ChainModel, "_walk", lambda self, q, frames, jacobians: chain_walk.walk(self, q, frames, jacobians)),
    (lateral, "box_least_squares", least_squares.box_least_squares),
    (_tip_parts, "box_least_squares", least_squares.box_least_squares),
    (alignment, "box_least_squares", least_squares.box_least_squares),
    (lateral, "_residual", lateral_residual.residual),
    (_lateral_search, "_candidates", lateral_node_pass.candidates),
    (_lateral_search, "_pairs", lateral_node_pass.pairs),
    (_tip_screen, "gaps", tip_screen.gaps), (tip, "gaps", tip_screen.gaps),
    (_tip_screen, "span_counts", tip_screen.span_counts), (tip, "span_counts", tip_screen.span_counts),
    (tip, "possible_tiled", tip_screen.possible_tiled), (tip, "bracket", tip_screen.bracket),
]


def bench_searches(case1, repeat: int) -> None:
    runs = _searches(case1)
    compiled = {name: _best(run, repeat) for name, run in runs.items()}
    fast = {name: run() for name, run in runs.items()}
    saved = [(owner, attr, getattr(owner, attr)) for owner, attr, _ in _TWINS]
    try:
        for owner, attr, twin in _TWINS:
            setattr(owner, attr, twin)
        for name, run in runs.items():
            slow = run()
            assert np.array_equal(fast[name].proven, slow.proven), name
            _line(f"whole {name} search (case1, 256 thumb samples, index seeds every 20 deg)",
                  _best(run, repeat), compiled[name])
    finally:
        for owner, attr, original in saved:
            setattr(owner, attr, original)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per figure (the best is printed)")
    args = parser.parse_args(argv)
    case1, case4 = handpinch.load_hand("case1"), handpinch.load_hand("case4")
    bench_walk(case4, args.repeat)
    bench_solve(case4, args.repeat)
    bench_tip_screen(args.repeat)
    bench_tip_bound(case4, args.repeat)
    bench_searches(case1, max(1, args.repeat // 2))
    bench_lateral_pruning(case4, max(1, args.repeat // 2))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"kernel: peak memory {peak:.0f} MB (maximum RSS of this process)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
