"""Evaluation results as dataclasses, with JSON export; ``results_io`` reads and writes ``.npz``.

Results of the paper's measure count configurations of each digit's joint grid. Results of the
converged measure (``PinchResult.measure == "converged"``) count the digit's sample set (its
grid, or scrambled-Sobol samples of its joint box) and carry two bounds: ``mask`` holds the
samples for which a partner configuration was found (the lower bound, a proof) and
``possible`` those no bound excluded (the upper bound); ``stderr`` is over the replicates.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import paper
from .errors import NotFoundError, ResultsError
from .grid import JointGrid
from .settings import PINCH_SETTINGS, PinchSettings, Settings

if TYPE_CHECKING:
    from .hand import Digit, Hand

#: Pinch types, in the order they are reported.
PINCHES: tuple[str, ...] = ("alignment", "no_thumb", "lateral", "tip")
PINCH_TITLES = {
    "alignment": "distal phalanx alignment (pulp / three-jaw chuck)",
    "no_thumb": "no-thumb pinch (index as reference)",
    "lateral": "lateral pinch (thumb pad vs index phalanges)",
    "tip": "tip pinch (fingertip distance)",
}
#: Version of the results format, the same for JSON and ``.npz``. ``results_io`` writes this one
#: and reads it and every older one; bump it when what is written changes.
FORMAT_VERSION = 4
FORMAT = f"handpinch-evaluation-{FORMAT_VERSION}"


@dataclass(frozen=True)
class DigitResult:
    """What one pinch detected for one digit.

    Attributes
    ----------
    digit : digit name.
    grid : the joint grid evaluated.
    mask : (N,) bool, configurations of the grid detected (union over partners and spans).
    evaluated : the denominator of the ratio (normally ``grid.size``).
    by_partner : partner digit -> (N,) bool, configurations detected with that partner.
    by_span : (S, N) bool, configurations detected at each span (lateral and tip pinch).
    by_segment : (K, N) bool, configurations detected on each index phalanx (lateral pinch).
    samples : (N, k) joint values of the sample set when it is not the grid (the converged
        measure's Sobol samples); then the masks index its rows, ``evaluated == N`` and ``grid``
        is the digit's seed grid. None: the masks index the grid.
    replicate : (N,) int16, the independent scramble each sample belongs to (None for a grid).
    possible : (N,) bool, samples not excluded (the upper bound; ``mask`` is the lower bound).
    possible_by_span : (S, N) bool; possible_by_segment : (K, N) bool, the same per span and
        per index phalanx.
    partner_q : partner digit -> the partner configuration found, NaN where none was: (N, k_p)
        for alignment and no-thumb pinch, (S, N, k_p) for lateral and tip pinch.
    """

    digit: str
    grid: JointGrid
    mask: np.ndarray
    evaluated: int
    by_partner: dict[str, np.ndarray] = field(default_factory=dict)
    by_span: np.ndarray | None = None
    by_segment: np.ndarray | None = None
    samples: np.ndarray | None = None
    replicate: np.ndarray | None = None
    possible: np.ndarray | None = None
    possible_by_span: np.ndarray | None = None
    possible_by_segment: np.ndarray | None = None
    partner_q: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def detected(self) -> int:
        """Number of detected configurations."""
        return int(np.count_nonzero(self.mask))

    @property
    def ratio(self) -> float:
        """Detected / evaluated."""
        return self.detected / self.evaluated if self.evaluated else float("nan")

    @property
    def ratio_low(self) -> float:
        """The lower bound of the ratio: ``ratio`` (configurations proven)."""
        return self.ratio

    @property
    def ratio_high(self) -> float:
        """The upper bound of the ratio: samples not excluded / evaluated (``ratio`` without bounds)."""
        if self.possible is None:
            return self.ratio
        return int(np.count_nonzero(self.possible)) / self.evaluated if self.evaluated else float("nan")

    @property
    def stderr(self) -> float:
        """Standard error of ``ratio`` over the replicates (NaN without replicates)."""
        return float(replicate_stderr(self.mask, self.replicate))

    @property
    def _bounded(self) -> bool:
        """Whether this is a result of the converged measure: a sample set of its own or bounds."""
        return self.samples is not None or self.possible is not None

    def angles(self, index: int | np.ndarray) -> np.ndarray:
        """Joint values of the configurations the masks index (sample rows, or grid indices)."""
        return self.samples[index] if self.samples is not None else self.grid.angles(index)

    def tally(self) -> dict[str, Any]:
        """Counts as plain data (with bounds, standard errors and the sample set when bounded)."""
        out: dict[str, Any] = {"evaluated": self.evaluated, "detected": self.detected, "ratio": self.ratio}
        if self.by_partner:
            out["by_partner"] = {k: int(np.count_nonzero(v)) for k, v in self.by_partner.items()}
        if self.by_span is not None:
            out["by_span"] = [int(c) for c in np.count_nonzero(self.by_span, axis=1)]
        if self.by_segment is not None:
            out["by_segment"] = [int(c) for c in np.count_nonzero(self.by_segment, axis=1)]
        if self._bounded:
            out.update(ratio_low=self.ratio_low, ratio_high=self.ratio_high, stderr=self.stderr,
                       sample_set="sobol" if self.samples is not None else "grid")
            if self.possible_by_span is not None:
                out["by_span_possible"] = [int(c) for c in np.count_nonzero(self.possible_by_span, axis=1)]
            if self.by_span is not None:
                out["by_span_stderr"] = [float(e) for e in replicate_stderr(self.by_span, self.replicate)]
        return out


def replicate_stderr(mask: np.ndarray, replicate: np.ndarray | None) -> Any:
    """Standard error of the ratio of ``mask`` from randomised-QMC replicates.

    Parameters
    ----------
    mask : (..., N) bool, over the samples on the last axis (so (S, N) span masks give (S,)).
    replicate : (N,) int, the replicate of each sample; None (a grid) gives NaN.

    Returns
    -------
    float or ndarray
        The standard deviation (ddof=1) of the replicates' ratios over sqrt(R), R the number of
        replicates: a float for a 1-D mask, shape ``mask.shape[:-1]`` otherwise. NaN with fewer
        than two replicates.
    """
    mask = np.asarray(mask, dtype=bool)
    if replicate is None:
        out = np.full(mask.shape[:-1], np.nan)
    else:
        ids, inverse = np.unique(np.asarray(replicate), return_inverse=True)
        if ids.size < 2:
            out = np.full(mask.shape[:-1], np.nan)
        else:
            # One replicate at a time: a one-hot (N, R) matrix would cost R times the mask.
            ratios = np.stack([mask[..., inverse.ravel() == r].mean(axis=-1) for r in range(ids.size)], axis=-1)
            out = ratios.std(axis=-1, ddof=1) / np.sqrt(ids.size)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class SamplingCheck:
    """The paper measure's tolerance beside its grid's own error (``handpinch.measure.limits``).

    Attributes
    ----------
    tolerance : the pinch's tolerance (radians for alignment, HL for lateral and tip pinch).
    grid_error : the largest turn of a distal direction (or move of a tip) within a grid cell
        of the digits the pinch read, in the same units.
    units : ``rad`` or ``HL``.
    below : the tolerance is ``sampling_limited`` when under ``below * grid_error``.
    """

    tolerance: float
    grid_error: float
    units: str
    below: float = 0.1

    @property
    def sampling_limited(self) -> bool:
        """The tolerance is far below the grid error: detections are coincidences of the grids."""
        return self.tolerance < self.below * self.grid_error

    def to_dict(self) -> dict[str, Any]:
        """Plain data, with the flag."""
        return {"tolerance": self.tolerance, "grid_error": self.grid_error, "units": self.units,
                "below": self.below, "sampling_limited": self.sampling_limited}


@dataclass(frozen=True)
class PinchResult:
    """One pinch type evaluated on a hand.

    ``settings`` are the typed settings the pinch was evaluated with
    (``Settings.for_pinch``); a mapping in their dict form is converted, spans taken from
    ``spans`` when it has none. ``spans`` are in hand lengths (lateral and tip pinch);
    ``not_applicable`` gives the reason when the hand cannot form this pinch (e.g. it has no
    index finger), with ``digits`` empty. ``measure`` is ``paper`` or ``converged``
    (``settings.MeasureSettings.kind``); ``sampling`` compares a paper-measure result's tolerance
    with its grids' own error (None for the converged measure).
    """

    pinch: str
    settings: PinchSettings
    digits: dict[str, DigitResult]
    spans: np.ndarray | None = None
    seconds: float = 0.0
    not_applicable: str | None = None
    measure: str = paper.MEASURE
    sampling: SamplingCheck | None = None

    def __post_init__(self) -> None:
        if isinstance(self.sampling, Mapping):
            data = {k: v for k, v in self.sampling.items() if k != "sampling_limited"}
            object.__setattr__(self, "sampling", SamplingCheck(**data))
        if self.measure not in paper.MEASURES:
            raise NotFoundError("measure", self.measure, paper.MEASURES)
        if isinstance(self.settings, Mapping):
            if self.pinch not in PINCH_SETTINGS:
                raise NotFoundError("pinch type", self.pinch, PINCH_SETTINGS)
            kind = PINCH_SETTINGS[self.pinch]
            data = dict(self.settings)
            if self.spans is not None and "spans_hl" in kind.__dataclass_fields__:
                data.setdefault("spans_hl", [float(v) for v in self.spans])
            object.__setattr__(self, "settings", kind.from_dict(data))

    def tally(self) -> dict[str, Any]:
        """Per digit counts as plain data."""
        if self.not_applicable:
            return {"not_applicable": self.not_applicable}
        return {name: r.tally() for name, r in self.digits.items()}


@dataclass(frozen=True)
class Evaluation:
    """All pinch types evaluated on one hand.

    Attributes
    ----------
    hand : hand name; hand_info : digits, joints and grid sizes as plain data.
    settings : the options used (a mapping in ``Settings.to_dict``'s form is converted).
    pinches : pinch type -> PinchResult.
    timing_s : seconds spent per stage.
    source : the file the results were loaded from, if any (named in error messages).
    """

    hand: str
    hand_info: dict[str, Any]
    settings: Settings
    pinches: dict[str, PinchResult]
    timing_s: dict[str, float] = field(default_factory=dict)
    source: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.settings, Mapping):
            object.__setattr__(self, "settings", Settings.from_dict(self.settings))

    def ratio(self, pinch: str, digit: str) -> float:
        """Detection ratio of a digit for a pinch (NaN where not applicable)."""
        result = self.pinches.get(pinch)
        if result is None or digit not in result.digits:
            return float("nan")
        return result.digits[digit].ratio

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape of ``handpinch evaluate --json``.

        ``measure`` says what the ratios are: ``{"kind": "paper"}`` for the paper's measure; for
        the converged measure its settings and ``"ratio_is": "lower"`` (each digit's ``ratio`` is
        the lower bound, between ``ratio_low`` and ``ratio_high`` in its tally). ``sampling``
        gives, per paper-measure pinch, its tolerance beside its grids' error and the flag
        ``sampling_limited`` (``SamplingCheck``). ``settings`` is
        ``Settings.to_dict`` whole, so that it reads back with ``Settings.from_dict``.
        """
        results = {name: p.tally() for name, p in self.pinches.items()}
        measure: dict[str, Any] = {"kind": self.settings.measure.kind}
        if self.settings.measure.kind == "converged":
            measure = {**self.settings.measure.to_dict(), "ratio_is": "lower"}
        return {
            "format": FORMAT,
            "hand": {"name": self.hand, **self.hand_info},
            "measure": measure,
            "settings": self.settings.to_dict(),
            "results": results,
            "spans_hl": {
                name: p.spans.tolist() for name, p in self.pinches.items() if p.spans is not None
            },
            "sampling": {name: p.sampling.to_dict() for name, p in self.pinches.items() if p.sampling is not None},
            "timing_s": self.timing_s,
        }

    def to_json(self, **kwargs) -> str:
        """``to_dict`` as a JSON string."""
        return json.dumps(_plain(self.to_dict()), **kwargs)

    def check_hand(self, hand: Hand) -> None:
        """Check that these results were computed for ``hand`` (e.g. before showing them on it).

        The hand must have every digit of the results with the same joints, each joint's grid
        (and sample set, if the digit has one) within the digit's range (tolerance 1e-9), and the
        same hand length (relative 1e-9).

        Raises
        ------
        ResultsError
            They do not match; the message names the results file (if loaded from one), both
            hands and what differs.
        """
        hl = self.hand_info.get("hand_length") if isinstance(self.hand_info, dict) else None

        def fail(reason: str) -> None:
            # 12 digits: lengths that differ beyond the 1e-9 tolerance must not print alike
            ours = f"'{self.hand}'" + (f" (HL {float(hl):.12g})" if isinstance(hl, (int, float)) else "")
            raise ResultsError(self.source, f"results were computed for hand {ours}, not for "
                                 f"'{hand.name}' (HL {hand.hand_length:.12g}): {reason}")

        if isinstance(hl, (int, float)) and not isinstance(hl, bool):
            if abs(float(hl) - hand.hand_length) > 1e-9 * max(abs(float(hl)), abs(hand.hand_length)):
                fail(f"hand length {float(hl):.12g} vs {hand.hand_length:.12g}")
        info_digits = self.hand_info.get("digits") if isinstance(self.hand_info, dict) else None
        expected: dict[str, tuple[str, ...]] = {}
        if isinstance(info_digits, dict):
            for name, d in info_digits.items():
                if isinstance(d, dict) and isinstance(d.get("joints"), list):
                    expected[name] = tuple(d["joints"])
        for p in self.pinches.values():
            for name, r in p.digits.items():
                expected.setdefault(name, r.grid.joints)
        for name, joints in expected.items():
            if name not in hand.digits:
                fail(f"it has no digit '{name}' (digits: {', '.join(hand.digits) or 'none'})")
            digit = hand.digits[name]
            if tuple(digit.joints) != joints:
                fail(f"digit '{name}' has joints ({', '.join(digit.joints)}), "
                     f"the results ({', '.join(joints)})")
        for pname, p in self.pinches.items():
            for name, r in p.digits.items():
                digit = hand.digits[name]
                if tuple(digit.joints) != tuple(r.grid.joints):
                    fail(f"digit '{name}' has joints ({', '.join(digit.joints)}), the {pname} "
                         f"results ({', '.join(r.grid.joints)})")
                reason = _outside_range(pname, r, digit)
                if reason:
                    fail(reason)


def _outside_range(pname: str, r: DigitResult, digit: Digit, tol: float = 1e-9) -> str | None:
    """Why ``r``'s grid or sample set is not within ``digit``'s joint ranges, or None if it is."""
    samples = None if r.samples is None else np.asarray(r.samples, dtype=float)
    if samples is not None and (samples.ndim != 2 or samples.shape[1] != len(digit.joints)):
        return f"the {pname} samples of digit '{r.digit}' have shape {samples.shape}, not (N, {len(digit.joints)})"
    for k, (joint, lo, hi) in enumerate(zip(digit.joints, digit.lower, digit.upper, strict=True)):
        values = {"grid": r.grid.values[k]}
        if samples is not None and len(samples):
            values["samples"] = samples[:, k]  # a sample set of its own: every sample, not two ends
        for what, v in values.items():
            first, last = float(np.min(v)), float(np.max(v))
            if not (lo - tol <= first and last <= hi + tol):
                return (f"{pname} {what} of joint '{joint}' ({r.digit}) spans [{first:g}, {last:g}], "
                        f"outside the hand's range [{float(lo):g}, {float(hi):g}]")
    return None


def _plain(obj: Any) -> Any:
    """Make numpy scalars and arrays JSON-serialisable; NaN becomes None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return _plain(obj.item())
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj
