"""The evaluations of a reproduction: declared first, then computed together on every core.

A reproduction is some thirty evaluations, most of them small (Res 1 grids, a thousand Sobol
samples), where one evaluation cannot keep two processes busy. So each stage of the report
declares what it needs (``Runs.add``), all of it runs at once, a whole evaluation per process,
heaviest first, and the stages then read their results (``Runs.get``). Every evaluation is
deterministic, so neither the number of processes nor the order changes a table.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from .. import paper
from ..evaluate import ProgressFactory, evaluate
from ..grid import JointGrid
from ..hand import Hand
from ..results import Evaluation
from ..settings import Settings

Log = Callable[[str], None]


@dataclass(frozen=True)
class Run:
    """One evaluation: a paper hand, the options and the pinch types.

    Attributes
    ----------
    case : the key of the hand in the reproduction's ``hands``.
    settings : every option of the evaluation.
    pinches : the pinch types evaluated.
    label : its name in the log.
    """

    case: str
    settings: Settings
    pinches: tuple[str, ...]
    label: str


@dataclass
class Runs:
    """Named evaluations: those wanted, and those done (computed here or given)."""

    wanted: dict[str, Run] = field(default_factory=dict)
    done: dict[str, Evaluation] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)

    def add(self, key: str, run: Run) -> str:
        """Ask for ``run`` under ``key``, unless it is done or asked for already; returns ``key``."""
        if key not in self.done and key not in self.wanted:
            self.wanted[key] = run
        return key

    def has(self, key: str) -> bool:
        return key in self.done or key in self.wanted

    def get(self, key: str) -> Evaluation:
        """The evaluation done under ``key``."""
        return self.done[key]

    def compute(self, hands: Mapping[str, Hand], jobs: int = 1, progress: ProgressFactory | None = None,
                log: Log | None = None) -> float:
        """Evaluate every wanted run; returns the wall seconds taken.

        With ``jobs`` > 1 the runs go to ``jobs`` processes, a whole evaluation each; with one
        process they run here, each under its own progress bar.
        """
        from ..parallel import map_blocks

        say = log or (lambda _msg: None)
        # The heaviest first, so that no long run starts last while the other processes idle.
        todo = sorted(self.wanted, key=lambda k: -weight(hands[self.wanted[k].case], self.wanted[k]))
        t0 = time.perf_counter()
        advance, close = (None, lambda: None) if progress is None or jobs <= 1 else progress(
            "reproduce: evaluations", len(todo))

        def task(key: str) -> tuple[str, Evaluation]:
            run = self.wanted[key]
            inner = progress if jobs <= 1 else None
            return key, evaluate(hands[run.case], run.settings, pinches=run.pinches, progress=inner, jobs=1)

        try:
            for n, (key, ev) in enumerate(map_blocks(task, todo, jobs=jobs), start=1):
                self.done[key] = ev
                self.seconds[key] = ev.timing_s["total"]
                say(f"{self.wanted[key].label}: {ev.timing_s['total']:.1f} s")
                if advance is not None:
                    advance(n)
        finally:
            close()
        self.wanted = {k: r for k, r in self.wanted.items() if k not in self.done}
        return time.perf_counter() - t0

    def total(self, keys: list[str]) -> float:
        """Seconds the evaluations ``keys`` took, summed over processes (those computed here)."""
        return float(sum(self.seconds.get(k, 0.0) for k in dict.fromkeys(keys)))


#: Seconds per unit of the square root of the hand's grid configurations (and per sample and span
#: under the converged measure), roughly: Case 4 on one core. They only order the runs (``weight``), so they need not be exact.
COST = {("paper", "alignment"): 5e-3, ("paper", "lateral"): 1e-3, ("paper", "tip"): 1e-4,
        ("converged", "alignment"): 1.4e-5, ("converged", "lateral"): 5e-6, ("converged", "tip"): 5e-6}


def weight(hand: Hand, run: Run) -> float:
    """A rough cost of ``run`` on ``hand`` in seconds of CPU, from its grids, tolerance and
    samples: what orders the runs, heaviest first. It changes no result."""
    s = run.settings
    g = s.grid
    scale = float(sum(JointGrid.for_digit(d, g.resolution, step_deg=g.step_deg).size
                      for d in hand.digits.values())) ** 0.5
    total = 0.0
    for pinch in run.pinches:
        kind = "alignment" if pinch == "no_thumb" else pinch
        cost = COST.get((s.measure.kind, kind), 0.0) * scale
        if s.measure.kind == "converged":
            spans = len(s.tip.spans_hl) if kind == "tip" else len(s.lateral.spans_hl) if kind == "lateral" else 1
            cost *= (s.measure.samples or 1) * spans
        elif kind == "alignment":
            cost *= (s.alignment.eps / paper.ALIGNMENT_EPS) ** 0.5  # more pairs reach the exact test
        total += cost
    return total
