"""Pickle-free ``.npz`` files of an :class:`~handpinch.results.Evaluation`, format-versioned.

A file holds one JSON string, ``meta``, and named arrays (``PINCH``, ``DIGIT`` as evaluated)::

    meta                          {"format", "hand", "hand_info", "settings", "timing_s",
                                   "pinches": {PINCH: {"settings", "seconds", "not_applicable", "measure",
                                                       "digits": {DIGIT: {"joints", "evaluated",
                                                                          "partners", "partner_q"}}}}}
    PINCH/spans                   (S,) float, hand lengths (lateral and tip pinch)
    PINCH/DIGIT/mask              (N,) bool
    PINCH/DIGIT/grid/K            1-D float, the samples of joint K
    PINCH/DIGIT/partner/OTHER     (N,) bool
    PINCH/DIGIT/by_span           (S, N) bool
    PINCH/DIGIT/by_segment        (K, N) bool

and, for the converged measure, where the digit has them (``DigitResult``'s fields)::

    PINCH/DIGIT/samples           (N, k) float, the sample set when it is not the grid
    PINCH/DIGIT/replicate         (N,) int16
    PINCH/DIGIT/possible          (N,) bool
    PINCH/DIGIT/possible_by_span  (S, N) bool
    PINCH/DIGIT/possible_by_segment  (K, N) bool
    PINCH/DIGIT/partner_q/OTHER   (N, k_p) or (S, N, k_p) float, NaN where no configuration was found

``N`` is the number of rows of ``samples`` when the digit has them, else the grid's size. Every
bool array is stored bit-packed along its last axis (``np.packbits``: uint8, ``ceil(N / 8)``
bytes per row, the first configuration in the high bit), so a mask takes an eighth of its
memory and writing a large grid's file is not spent compressing bytes of 0 and 1.

Formats, each read by this module:

- ``handpinch-evaluation-1``: a pinch's ``settings`` are a partial dict (no spans, which are
  the evaluation's; lateral pinch also names its index digit).
- ``handpinch-evaluation-2``: a pinch's ``settings`` are its typed settings' ``to_dict``.
- ``handpinch-evaluation-3``: as 2, with each pinch's ``measure`` and the converged measure's
  arrays. A file of an older format holds the paper's measure.
- ``handpinch-evaluation-4``: as 3, with the bool arrays bit-packed; older formats store them
  as bool.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import HandpinchError, ResultsError
from .files import atomic_binary
from .grid import JointGrid
from .paper import MEASURES
from .results import FORMAT, DigitResult, Evaluation, PinchResult, SamplingCheck, _plain
from .settings import PINCH_SETTINGS, PinchSettings, Settings

#: The message for a file that is not results written by ``save_results``.
NOT_RESULTS = "not a handpinch results file (.npz written by handpinch evaluate --out)"
_MISSING = object()


class _Malformed(Exception):
    """Internal: a results file is malformed; the message says where."""


def save_results(evaluation: Evaluation, path: str | os.PathLike) -> Path:
    """Write ``evaluation`` to a ``.npz`` file of the current format; return its path."""
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {"format": FORMAT, "hand": evaluation.hand, "hand_info": evaluation.hand_info,
                            "settings": evaluation.settings.to_dict(), "timing_s": evaluation.timing_s,
                            "pinches": {}}
    for pname, p in evaluation.pinches.items():
        pm: dict[str, Any] = {"settings": p.settings.to_dict(), "seconds": p.seconds,
                              "not_applicable": p.not_applicable, "measure": p.measure, "digits": {}}
        if p.sampling is not None:
            pm["sampling"] = p.sampling.to_dict()
        if p.spans is not None:
            arrays[f"{pname}/spans"] = p.spans
        for dname, r in p.digits.items():
            key = f"{pname}/{dname}"
            arrays[f"{key}/mask"] = r.mask
            for k, v in enumerate(r.grid.values):
                arrays[f"{key}/grid/{k}"] = v
            for partner, m in r.by_partner.items():
                arrays[f"{key}/partner/{partner}"] = m
            for name in _OPTIONAL:
                if getattr(r, name) is not None:
                    arrays[f"{key}/{name}"] = np.asarray(getattr(r, name))
            for partner, q in r.partner_q.items():
                arrays[f"{key}/partner_q/{partner}"] = np.asarray(q, dtype=float)
            pm["digits"][dname] = {"joints": list(r.grid.joints), "evaluated": r.evaluated,
                                   "partners": list(r.by_partner), "partner_q": list(r.partner_q)}
        meta["pinches"][pname] = pm
    arrays = {k: np.packbits(v, axis=-1) if v.dtype == bool else v for k, v in arrays.items()}
    arrays["meta"] = np.array(json.dumps(_plain(meta)))
    path = Path(path)
    # Every array is packed bits, float, int16 or a JSON string built above: nothing needs pickling.
    # (``allow_pickle`` is not passed: numpy before 2.2 would store it as an array.) Written
    # whole or not at all, so an interrupted run leaves no truncated file.
    with atomic_binary(path) as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]  # the stub types **kwds as that flag
    return path


def load_results(path: str | os.PathLike) -> Evaluation:
    """Read a results file of any format in ``READERS`` (never unpickles).

    Raises
    ------
    ResultsError
        The file is missing, not an ``.npz`` of arrays, malformed (the message names the key or
        array at fault) or of a format this version does not read.
    """
    path = Path(path)
    if not path.is_file():
        raise ResultsError(path, "no such results file")
    try:
        loaded = np.load(path, allow_pickle=False)
    except Exception:  # noqa: BLE001 -- numpy's messages (pickle advice included) are not ours
        raise ResultsError(path, NOT_RESULTS) from None
    if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array
        raise ResultsError(path, NOT_RESULTS)
    try:
        with loaded as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception:  # noqa: BLE001 -- e.g. a pickled (object) array inside the archive
        raise ResultsError(path, NOT_RESULTS) from None
    try:
        return _decode(arrays, path)
    except ResultsError:
        raise
    except (_Malformed, HandpinchError) as exc:
        raise ResultsError(path, f"{NOT_RESULTS}: {exc}") from None
    except Exception:  # noqa: BLE001 -- anything else malformed: still our error
        raise ResultsError(path, NOT_RESULTS) from None


# --------------------------------------------------------------------------- format versions

#: ``(pinch, its meta settings, the evaluation's settings, its spans or None) -> its settings``
SettingsReader = Callable[[str, dict, Settings, "np.ndarray | None"], PinchSettings]


def _pinch_settings_1(pinch: str, raw: dict, settings: Settings, spans: np.ndarray | None) -> PinchSettings:
    """Format 1 recorded part of a pinch's settings; the rest is the evaluation's."""
    base = settings.for_pinch(pinch)
    names = {f.name for f in fields(base)}
    known = {k: v for k, v in raw.items() if k in names}  # lateral's "index" is not a setting
    if spans is not None and "spans_hl" in names:
        known["spans_hl"] = spans.tolist()
    return replace(base, **known)


def _pinch_settings_2(pinch: str, raw: dict, settings: Settings, spans: np.ndarray | None) -> PinchSettings:
    """Format 2 records each pinch's typed settings whole."""
    return PINCH_SETTINGS[pinch].from_dict(raw)


#: The formats ``load_results`` reads, each with how it records a pinch's settings.
READERS: dict[str, SettingsReader] = {
    "handpinch-evaluation-1": _pinch_settings_1,
    "handpinch-evaluation-2": _pinch_settings_2,
    "handpinch-evaluation-3": _pinch_settings_2,
    FORMAT: _pinch_settings_2,
}
#: The formats whose bool arrays are bit-packed.
_PACKED = frozenset({FORMAT})
#: The optional arrays of a digit, as ``DigitResult`` names them (format 3 and later).
_OPTIONAL = ("by_span", "by_segment", "samples", "replicate", "possible", "possible_by_span",
             "possible_by_segment")


# --------------------------------------------------------------------------- decoding


def _decode(arrays: dict[str, np.ndarray], path: Path) -> Evaluation:
    meta = _meta(arrays)
    fmt = meta.get("format", _MISSING)
    if fmt is _MISSING:
        raise _Malformed("'meta.format' is missing")
    if not isinstance(fmt, str) or fmt not in READERS:
        raise ResultsError(path, f"results format {fmt!r} is not one this handpinch reads "
                                 f"({', '.join(READERS)}); was it written by a newer version?")
    for key, kind in (("hand", str), ("hand_info", dict), ("settings", dict),
                      ("timing_s", dict), ("pinches", dict)):
        _need(meta.get(key, _MISSING), kind, f"meta.{key}")
    settings = _settings(lambda: Settings.from_dict(meta["settings"]), "meta.settings")
    store = _Arrays(arrays, packed=fmt in _PACKED)
    pinches = {}
    for pname, pm in meta["pinches"].items():
        pinches[pname] = _pinch(pname, pm, store, settings, READERS[fmt])
    return Evaluation(meta["hand"], meta["hand_info"], settings, pinches, meta["timing_s"], source=path)


def _meta(arrays: dict[str, np.ndarray]) -> dict:
    if "meta" not in arrays:
        raise _Malformed("no 'meta' entry")
    raw = arrays.pop("meta")
    if raw.ndim != 0 or raw.dtype.kind != "U":
        raise _Malformed("'meta' is not a JSON string")
    try:
        meta = json.loads(str(raw))
    except ValueError:
        raise _Malformed("'meta' is not valid JSON") from None
    return _need(meta, dict, "meta")


def _pinch(pname: str, pm: Any, store: _Arrays, settings: Settings, reader: SettingsReader) -> PinchResult:
    where = f"meta.pinches.{pname}"
    _need(pm, dict, where)
    if pname not in PINCH_SETTINGS:
        raise _Malformed(f"unknown pinch type '{pname}' in 'meta.pinches' (valid: {', '.join(PINCH_SETTINGS)})")
    for key, kind in (("settings", dict), ("seconds", (int, float)), ("digits", dict)):
        _need(pm.get(key, _MISSING), kind, f"{where}.{key}")
    not_applicable = _need(pm.get("not_applicable"), (str, type(None)), f"{where}.not_applicable")
    measure = _need(pm.get("measure", "paper"), str, f"{where}.measure")  # older formats: the paper's
    if measure not in MEASURES:
        raise _Malformed(f"'{where}.measure' must be one of {', '.join(MEASURES)}, got {measure!r}")
    spans = store.get(f"{pname}/spans", required=False)
    if spans is not None and (spans.ndim != 1 or spans.dtype.kind != "f"):
        raise _Malformed(f"array '{pname}/spans' must be a 1-D float array")
    typed = _settings(lambda: reader(pname, pm["settings"], settings, spans), f"{where}.settings")
    digits = {dname: _digit(f"{where}.digits.{dname}", f"{pname}/{dname}", dname, dm, store)
              for dname, dm in pm["digits"].items()}
    sampling = _need(pm.get("sampling"), (dict, type(None)), f"{where}.sampling")
    try:
        check = None if sampling is None else SamplingCheck(
            **{k: v for k, v in sampling.items() if k != "sampling_limited"})
    except TypeError as exc:
        raise _Malformed(f"'{where}.sampling' is malformed: {exc}") from None
    return PinchResult(pname, typed, digits, spans, float(pm["seconds"]), not_applicable, measure, check)


def _digit(where: str, key: str, dname: str, dm: Any, store: _Arrays) -> DigitResult:
    _need(dm, dict, where)
    joints = _need(dm.get("joints", _MISSING), list, f"{where}.joints")
    for j in joints:
        _need(j, str, f"{where}.joints")
    evaluated = _need(dm.get("evaluated", _MISSING), int, f"{where}.evaluated")
    partners = _need(dm.get("partners", _MISSING), list, f"{where}.partners")
    solved = _need(dm.get("partner_q", []), list, f"{where}.partner_q")
    values = []
    for k in range(len(joints)):
        v = store.get(f"{key}/grid/{k}")
        if v.ndim != 1 or v.dtype.kind != "f":
            raise _Malformed(f"array '{key}/grid/{k}' must be a 1-D float array")
        values.append(v)
    grid = JointGrid(tuple(joints), tuple(values))
    samples = store.get(f"{key}/samples", required=False)
    if samples is not None and (samples.ndim != 2 or samples.shape[1] != len(joints) or samples.dtype.kind != "f"):
        raise _Malformed(f"array '{key}/samples' must be float of shape (N, {len(joints)}), "
                         f"got {samples.dtype} {samples.shape}")
    n = grid.size if samples is None else samples.shape[0]
    replicate = store.get(f"{key}/replicate", required=False)
    if replicate is not None and (replicate.shape != (n,) or replicate.dtype.kind not in "iu"):
        raise _Malformed(f"array '{key}/replicate' must be integer of shape ({n},), "
                         f"got {replicate.dtype} {replicate.shape}")
    return DigitResult(
        digit=dname,
        grid=grid,
        mask=store.mask(f"{key}/mask", n),
        evaluated=evaluated,
        by_partner={str(q): store.mask(f"{key}/partner/{q}", n) for q in partners},
        by_span=store.mask(f"{key}/by_span", n, rows=True, required=False),
        by_segment=store.mask(f"{key}/by_segment", n, rows=True, required=False),
        samples=samples,
        replicate=replicate,
        possible=store.mask(f"{key}/possible", n, required=False),
        possible_by_span=store.mask(f"{key}/possible_by_span", n, rows=True, required=False),
        possible_by_segment=store.mask(f"{key}/possible_by_segment", n, rows=True, required=False),
        partner_q={str(q): store.configurations(f"{key}/partner_q/{q}", n) for q in solved},
    )


class _Arrays:
    """The arrays of a results file, fetched by key with their shape and type checked."""

    def __init__(self, arrays: dict[str, np.ndarray], *, packed: bool = False) -> None:
        self._arrays = arrays
        self._packed = packed

    def get(self, key: str, required: bool = True) -> Any:
        if key not in self._arrays:
            if required:
                raise _Malformed(f"missing array '{key}'")
            return None
        return self._arrays[key]

    def mask(self, key: str, n: int, rows: bool = False, required: bool = True) -> Any:
        """A bool array of shape (n,), or (any, n) with ``rows``."""
        a = self.get(key, required)
        if a is None:
            return None
        width, kind = ((n + 7) // 8, np.uint8) if self._packed else (n, bool)
        shape_ok = (a.ndim == 2 and a.shape[1] == width) if rows else a.shape == (width,)
        if a.dtype != kind or not shape_ok:
            want = f"(S, {width})" if rows else f"({width},)"
            what = f"bit-packed uint8 ({n} bits per row)" if self._packed else "bool"
            raise _Malformed(f"array '{key}' must be {what} of shape {want}, got {a.dtype} {a.shape}")
        if self._packed:
            a = np.unpackbits(a, axis=-1, count=n).view(bool)
        return a


    def configurations(self, key: str, n: int) -> Any:
        """A float array of partner configurations, (n, k) or (S, n, k)."""
        a = self.get(key)
        if a.dtype.kind != "f" or a.ndim not in (2, 3) or a.shape[-2] != n:
            raise _Malformed(f"array '{key}' must be float of shape ({n}, k) or (S, {n}, k), "
                             f"got {a.dtype} {a.shape}")
        return a


def _settings(build: Callable[[], Any], where: str) -> Any:
    """``build()``, its OptionError (a value the settings refuse) named as at ``where``."""
    try:
        return build()
    except HandpinchError as exc:  # OptionError, NotFoundError
        raise _Malformed(f"'{where}': {exc}") from None


def _need(value: Any, kind: type | tuple[type, ...], what: str) -> Any:
    """``value`` if it is of ``kind`` (bool never counts as a number), else _Malformed naming ``what``."""
    if value is _MISSING:
        raise _Malformed(f"'{what}' is missing")
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        raise _Malformed(f"'{what}' must be {names}, got {type(value).__name__}")
    return value
