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
    weight : a rough cost (seconds of CPU); the heaviest run first, so that no long run starts
        last while the other processes idle. It changes no result.
    """

    case: str
    settings: Settings
    pinches: tuple[str, ...]
    label: str
    weight: float = 1.0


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
        todo = sorted(self.wanted, key=lambda k: -self.wanted[k].weight)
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


def grid_scale(hand: Hand, resolution: str) -> float:
    """The square root of the configurations of all the hand's digit grids at ``resolution``: how
    an evaluation's cost grows with its grids, roughly, to order the runs (``Run.weight``)."""
    return float(sum(JointGrid.for_digit(d, resolution).size for d in hand.digits.values())) ** 0.5
