"""The candidates of a sweep: which model and which values of the varied xacro args.

A grid is the Cartesian product of every parameter's values; ``sobol`` (scrambled, from
``scipy.stats.qmc``) and ``random`` draw ``n`` points of the unit cube from the design's seed
and map each coordinate onto its parameter's range (or onto one of its values), so the same
file always gives the same candidates in the same order.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .spec import SweepSpec


@dataclass(frozen=True)
class Candidate:
    """One design to evaluate: its position in the sweep, its model file and its varied args."""

    index: int
    model: Path
    params: dict[str, Any]


def points(spec: SweepSpec) -> list[dict[str, Any]]:
    """The design's parameter values, one mapping per point (one empty mapping without parameters)."""
    params = spec.parameters
    if not params:
        return [{}]
    if spec.design == "grid":
        return [dict(zip((p.name for p in params), combo, strict=True))
                for combo in itertools.product(*(p.grid_values() for p in params))]
    assert spec.n is not None
    if spec.design == "sobol":
        from scipy.stats import qmc

        # Sobol' points are balanced for powers of two; other n are still well spread, and the
        # warning about it would only be noise to a designer who asked for n.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            unit = qmc.Sobol(d=len(params), scramble=True, seed=spec.seed).random(spec.n)
    else:
        unit = np.random.default_rng(spec.seed).random((spec.n, len(params)))
    return [{p.name: _plain(p.at(float(u[k]))) for k, p in enumerate(params)} for u in unit]


def candidates(spec: SweepSpec) -> list[Candidate]:
    """Every candidate of the sweep: each model with each design point, in a fixed order."""
    out: list[Candidate] = []
    for model in spec.models:
        for values in points(spec):
            out.append(Candidate(len(out), model, values))
    return out


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value
