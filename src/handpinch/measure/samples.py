"""Sample sets of a digit's joint box: scrambled Sobol replicates, or the digit's own grid.

A converged ratio is the fraction of a digit's joint-space volume from which a pinch can be
formed, so it is estimated as a mean over samples of the joint box. Sobol points (randomised
quasi-Monte Carlo) cover the box more evenly than random points; ``R`` independently scrambled
replicates give an honest standard error, the spread of the ``R`` replicate means divided by
``sqrt(R)``, which a single quasi-random sequence cannot give. The digit's grid can be the sample
set instead: it is deterministic (no standard error), and an endpoint-inclusive grid puts extra
weight on the joint limits (``docs/measures.md``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from ..errors import OptionError
from ..grid import JointGrid
from ..kinematics import check_memory


@dataclass(frozen=True, eq=False)
class SampleSet:
    """Joint values of one digit at which a measure is evaluated.

    Attributes
    ----------
    angles : (N, k) float64 joint values, inside the box.
    replicate : (N,) int16, the independent scramble each sample belongs to; None for a grid.
    kind : ``"sobol"`` or ``"grid"``.
    seed : the seed of the scrambles (None for a grid).
    """

    angles: np.ndarray
    replicate: np.ndarray | None
    kind: str
    seed: int | None

    @property
    def size(self) -> int:
        """Number of samples."""
        return int(self.angles.shape[0])


def sobol_samples(lower: np.ndarray, upper: np.ndarray, n: int, seed: int = 0,
                  replicates: int = 16) -> SampleSet:
    """``n`` points of the box ``[lower, upper]`` as ``replicates`` independent scrambled Sobol sets.

    Parameters
    ----------
    lower, upper : (k,) the joint box.
    n : total number of samples, rounded up to a multiple of ``replicates`` (a power of two per
        replicate keeps Sobol's balance properties; 16384 = 16 x 1024 does).
    seed : seeds the scrambles, so the same arguments give the same samples.
    replicates : number of independent scrambles (at least 2, for a standard error).

    Returns
    -------
    SampleSet
        Replicate ``r`` holds rows ``r * m .. (r + 1) * m - 1`` with ``m = ceil(n / replicates)``.
    """
    lower = np.asarray(lower, dtype=float).reshape(-1)
    upper = np.asarray(upper, dtype=float).reshape(-1)
    if lower.shape != upper.shape or not np.all(lower <= upper):
        raise OptionError("samples", f"the joint box needs lower <= upper, got {lower} and {upper}")
    if replicates < 2:
        raise OptionError("replicates", f"must be at least 2 (for a standard error), got {replicates}")
    if n < replicates:
        raise OptionError("samples", f"must be at least the number of replicates ({replicates}), got {n}")
    per = math.ceil(n / replicates)
    streams = np.random.SeedSequence(seed).spawn(replicates)
    parts = []
    with warnings.catch_warnings():
        # A replicate size that is not a power of two only loosens Sobol's balance a little;
        # the standard error, taken from the replicates, stays valid.
        warnings.simplefilter("ignore", category=UserWarning)
        for stream in streams:
            engine = qmc.Sobol(d=lower.size, scramble=True, seed=np.random.default_rng(stream))
            parts.append(engine.random(per))
    unit = np.vstack(parts) if lower.size else np.zeros((per * replicates, 0))
    angles = lower + unit * (upper - lower)
    replicate = np.repeat(np.arange(replicates, dtype=np.int16), per)
    return SampleSet(angles, replicate, "sobol", int(seed))


def grid_samples(grid: JointGrid) -> SampleSet:
    """The grid's configurations, in its flat (C) order, as a deterministic sample set.

    Raises
    ------
    MemoryBudgetError
        Before allocating, when the joint values (and the flat indices they come from) would
        not fit: a grid that large is a sample set no search could finish; give ``--samples``.
    """
    check_memory(grid.size * (grid.ndim + 2) * 8,
                 f"joint values of {grid.size:,} grid configurations as the converged measure's samples "
                 f"(--samples N samples the joint box instead)")
    return SampleSet(np.asarray(grid.angles(np.arange(grid.size)), dtype=float), None, "grid", None)
