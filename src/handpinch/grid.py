"""Joint grids: the sampled values of each joint of a digit, and their Cartesian product.

A configuration of a digit is one sample per joint; configurations are numbered in C order
(the last joint varies fastest), so a flat index maps back to joint values with
``numpy.unravel_index``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import MemoryBudgetError, NotFoundError, OptionError

RESOLUTIONS = ("res1", "res2", "res3", "res4", "res5")

# Section 5.2 of the paper: samples for the three joint ranges it uses at Res 1-3. Endpoints are
# included (numpy.linspace), which is the reading that reproduces Tables 11 and 12 exactly.
# Res 4 and Res 5 go past the paper, to see how its measures behave on finer grids: 1.5 and 2
# times the Res 3 samples of each range (rounded half up).
PAPER_SAMPLES: dict[int, tuple[int, ...]] = {
    90: (9, 18, 30, 45, 60),
    60: (6, 12, 20, 30, 40),
    130: (11, 22, 33, 50, 66),
}
# For any other range: one sample per this many degrees, so 90 deg gives 9 / 18 / 30 / 45 / 60
# as above.
RESOLUTION_STEP_DEG = {"res1": 10.0, "res2": 5.0, "res3": 3.0, "res4": 2.0, "res5": 1.5}
# Most samples one joint may get: a range of 1e308 rad or a step of 1e-300 deg must not reach
# math.floor (OverflowError on infinity) or numpy.linspace (a request for exabytes).
MAX_JOINT_SAMPLES = 1_000_000


def _checked_count(count: float, lower: float, upper: float) -> float:
    if not count <= MAX_JOINT_SAMPLES:  # also catches NaN
        raise MemoryBudgetError(f"range [{lower:g}, {upper:g}] would need {count:.3g} samples, more than "
                                f"{MAX_JOINT_SAMPLES:,}; give a narrower range (hand spec 'ranges') or a coarser step")
    return count


def samples_for_range(lower: float, upper: float, resolution: str) -> int:
    """Number of samples for a joint range at a paper resolution preset.

    The paper's own ranges (90, 60 and 130 degrees) get its published counts at Res 1-3 and
    1.5 and 2 times its Res 3 counts at Res 4 and Res 5; any other range gets
    ``round(range / step)`` samples (at least 2), with steps of 10, 5, 3, 2 and 1.5 degrees.
    A zero-width range gets one sample.

    Parameters
    ----------
    lower, upper : range in radians.
    resolution : ``res1`` .. ``res5`` (Res 1-3 are the paper's).
    """
    if resolution not in RESOLUTIONS:
        raise NotFoundError("resolution", resolution, RESOLUTIONS)
    width_deg = math.degrees(upper - lower)
    if width_deg < 0:
        raise OptionError("range", f"inverted joint range [{lower}, {upper}]")
    if width_deg < 1e-9:
        return 1
    level = RESOLUTIONS.index(resolution)
    for degrees, counts in PAPER_SAMPLES.items():
        if abs(width_deg - degrees) < 1e-6:
            return counts[level]
    # Half up, not to even: 45 deg at Res 1 gives 5 samples like 55 deg gives 6.
    count = _checked_count(width_deg / RESOLUTION_STEP_DEG[resolution], lower, upper)
    return max(2, math.floor(count + 0.5))


def samples_for_step(lower: float, upper: float, step_deg: float) -> int:
    """Number of samples so that consecutive samples are at most ``step_deg`` apart."""
    if not step_deg > 0:
        raise OptionError("step_deg", f"grid step must be positive, got {step_deg} deg")
    width_deg = math.degrees(upper - lower)
    if width_deg < 1e-9:
        return 1
    return max(2, math.ceil(_checked_count(width_deg / step_deg, lower, upper) - 1e-9) + 1)


@dataclass(frozen=True)
class JointGrid:
    """Samples of each joint of a digit.

    Attributes
    ----------
    joints : joint names, root to tip (the grid's axes, in order).
    values : one 1-D array of samples per joint (radians, or metres for prismatic joints).
    """

    joints: tuple[str, ...]
    values: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        """Refuse mismatched joints and sample arrays (OptionError names ``values``)."""
        if len(self.joints) != len(self.values):
            raise OptionError("values", f"{len(self.joints)} joints but {len(self.values)} sample arrays")
        for joint, v in zip(self.joints, self.values, strict=True):
            if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
                raise OptionError("values", f"joint '{joint}': samples must be a non-empty finite 1-D array")

    @classmethod
    def from_ranges(
        cls,
        joints: tuple[str, ...],
        lower: np.ndarray,
        upper: np.ndarray,
        *,
        resolution: str | None = "res1",
        step_deg: float | None = None,
        samples: Mapping[str, int] | None = None,
    ) -> JointGrid:
        """Evenly spaced samples, endpoints included, per joint range.

        Parameters
        ----------
        joints, lower, upper : joint names and their ranges.
        resolution : a paper preset (``res1``, ``res2``, ``res3``); ignored if ``step_deg`` given.
        step_deg : largest spacing between samples, in degrees.
        samples : explicit sample counts for some joints (override the rule).
        """
        values = []
        for joint, lo, hi in zip(joints, lower, upper, strict=True):
            try:
                if samples and joint in samples:
                    n = int(_checked_count(samples[joint], lo, hi))
                elif step_deg is not None:
                    n = samples_for_step(lo, hi, step_deg)
                else:
                    n = samples_for_range(lo, hi, resolution or "res1")
            except MemoryBudgetError as exc:
                raise MemoryBudgetError(f"joint '{joint}': {exc}") from None
            if n < 1:
                raise OptionError("samples", f"joint '{joint}': sample count must be >= 1, got {n}")
            values.append(np.linspace(lo, hi, n))
        return cls(tuple(joints), tuple(values))

    @classmethod
    def for_digit(
        cls,
        digit,
        resolution: str | None = "res1",
        *,
        step_deg: float | None = None,
        ranges: Mapping[str, tuple[float, float]] | None = None,
    ) -> JointGrid:
        """The grid of a ``handpinch.hand.Digit`` at a resolution preset or a step.

        ``ranges`` overrides some joints' ranges (``joint -> (lower, upper)``, radians); the
        override is resampled with the same rule as a model range.
        """
        lower, upper = digit.lower.copy(), digit.upper.copy()
        for joint, (lo, hi) in (ranges or {}).items():
            if joint not in digit.joints:
                raise NotFoundError("joint", joint, digit.joints, where=f"digit {digit.name}")
            k = digit.joints.index(joint)
            lower[k], upper[k] = lo, hi
        # A prismatic joint's range is in metres, so the angular rule cannot size it: it gets the
        # samples of a 90-degree revolute joint at the same resolution or step.
        units = getattr(digit, "units", ()) or ("rad",) * len(digit.joints)
        samples = {}
        for joint, unit in zip(digit.joints, units, strict=True):
            if unit == "m":
                quarter = math.pi / 2
                samples[joint] = (samples_for_step(0.0, quarter, step_deg) if step_deg is not None
                                  else samples_for_range(0.0, quarter, resolution or "res1"))
        return cls.from_ranges(digit.joints, lower, upper, resolution=resolution, step_deg=step_deg,
                               samples=samples)

    @property
    def shape(self) -> tuple[int, ...]:
        """Samples per joint."""
        return tuple(v.size for v in self.values)

    @property
    def size(self) -> int:
        """Number of configurations (product of the shape)."""
        return math.prod(self.shape)

    @property
    def ndim(self) -> int:
        """Number of joints."""
        return len(self.joints)

    def angles(self, index: int | np.ndarray) -> np.ndarray:
        """Joint values of configurations given by flat index.

        Parameters
        ----------
        index : a flat configuration index, or an array of them.

        Returns
        -------
        ndarray, shape (ndim,) for a scalar index, (n, ndim) for an array.
        """
        idx = np.asarray(index)
        if np.any(idx < 0) or np.any(idx >= self.size):
            raise IndexError(f"configuration index out of range [0, {self.size})")
        multi = np.unravel_index(idx, self.shape)
        return np.stack([v[m] for v, m in zip(self.values, multi, strict=True)], axis=-1)

    def index(self, sample_indices: np.ndarray) -> np.ndarray:
        """Flat configuration index from per-joint sample indices, shape (..., ndim)."""
        s = np.asarray(sample_indices)
        return np.ravel_multi_index(tuple(np.moveaxis(s, -1, 0)), self.shape)

    def describe(self) -> list[dict]:
        """Per joint: name, range and sample count, as plain data for reports and JSON."""
        return [
            {"joint": j, "lower": float(v[0]), "upper": float(v[-1]), "samples": int(v.size)}
            for j, v in zip(self.joints, self.values, strict=True)
        ]
