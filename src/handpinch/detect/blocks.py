"""Detectors as an index over the partners and a test of one block of reference configurations.

Every pinch detector compares each configuration of a *reference* digit (the thumb, or the
index for no-thumb pinch) with every configuration of its partners. Its partners are indexed
once (``__init__``); the reference's configurations can then come in blocks of any size, in any
order, in any process (``block``), and the blocks' findings are combined into the detector's
result (``finish``). Nothing a block finds depends on another block, so the result is the same,
bit for bit, whether the reference comes whole, in blocks, or in blocks spread over processes:
that is what lets ``handpinch.evaluate`` stream a grid larger than memory and use every core.

A detector's ``block`` may keep state between calls (alignment remembers which partner
configurations are already detected, to skip pairs it need not test), but only state that
saves work, never state that changes what it returns.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

#: Reference configurations per block of ``run_whole`` (the in-memory path).
WHOLE_BLOCK = 1 << 20


@dataclass(frozen=True, eq=False)
class BlockHits:
    """What one block of reference configurations found.

    Attributes
    ----------
    reference : ndarray of bool, shape (R, B)
        Per row of the detector's reference masks (``BlockDetector.reference_rows``), the
        block's configurations detected.
    partner : dict of str to ndarray of int64
        Per partner mask (``BlockDetector.partner_shapes``), flat indices of its entries set by
        this block; an index may repeat.
    """

    reference: np.ndarray
    partner: dict[str, np.ndarray]


class BlockDetector(Protocol):
    """A pinch detector with its partners indexed: see the module docstring."""

    #: Rows of the reference masks.
    reference_rows: int
    #: Shape of each partner mask that ``block`` reports hits into.
    partner_shapes: dict[str, tuple[int, ...]]
    @property
    def min_block(self) -> int | None:
        """Fewest reference configurations worth a block of their own (``handpinch.stream``
        then cuts kinematic blocks into parts of at least this many), or None for whole
        kinematic blocks only (a detector whose per-block cost is large)."""
        ...

    def block(self, distal: np.ndarray, tip: np.ndarray) -> BlockHits:
        """Test reference configurations given by their distal-joint and tip positions, (B, 3)."""
        ...

    def finish(self, reference: np.ndarray, partner: dict[str, np.ndarray]) -> Any:
        """The detector's result from the reference masks (R, N) and the partner masks."""
        ...


class Collector:
    """Combines the hits of consecutive blocks into a detector's masks.

    Parameters
    ----------
    detector : the detector whose blocks are collected.
    n : reference configurations in all.
    reference : the (R, n) bool array to fill, zeroed, or None for a new one. Pass one in memory
        shared with worker processes forked after this (``handpinch.parallel.shared_array``), and
        a worker can write its block's rows in place (``write``) and send back only the partner
        hits.
    """

    def __init__(self, detector: BlockDetector, n: int, *, reference: np.ndarray | None = None) -> None:
        self.detector = detector
        shape = (detector.reference_rows, n)
        if reference is not None and reference.shape != shape:
            raise ValueError(f"reference masks of shape {reference.shape}, expected {shape}")
        self.reference = np.zeros(shape, dtype=bool) if reference is None else reference
        self.partner = {k: np.zeros(shape, dtype=bool) for k, shape in detector.partner_shapes.items()}

    def add(self, start: int, hits: BlockHits) -> None:
        """Record the hits of the block whose first configuration is ``start``."""
        self.write(start, hits.reference)
        self.add_partner(hits.partner)

    def write(self, start: int, reference: np.ndarray) -> None:
        """Record a block's reference rows (R, B), its first configuration ``start``."""
        self.reference[:, start:start + reference.shape[1]] = reference

    def add_partner(self, partner: dict[str, np.ndarray]) -> None:
        """Record a block's partner hits (``BlockHits.partner``)."""
        for key, idx in partner.items():
            self.partner[key].reshape(-1)[idx] = True

    def result(self) -> Any:
        """The detector's result over every block added."""
        return self.detector.finish(self.reference, self.partner)


def run_whole(detector: BlockDetector, distal: np.ndarray, tip: np.ndarray,
              progress: Callable[[int], None] | None = None, block: int = WHOLE_BLOCK) -> Any:
    """Run a detector on a reference held whole in memory, ``block`` configurations at a time.

    Parameters
    ----------
    detector : the detector, partners indexed.
    distal, tip : ndarray, shape (N, 3), the reference's positions.
    progress : called with the number of reference configurations done after each block.
    block : configurations per block.
    """
    n = distal.shape[0]
    out = Collector(detector, n)
    for start in range(0, n, block):
        stop = min(n, start + block)
        out.add(start, detector.block(distal[start:stop], tip[start:stop]))
        if progress is not None:
            progress(stop)
    if n == 0 and progress is not None:
        progress(0)
    return out.result()
