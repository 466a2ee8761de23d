"""A reference digit's grid streamed block by block through a block detector, on the local cores.

The reference digit (the thumb, or the index for no-thumb pinch) usually has by far the largest
grid: 518 million configurations for Case 4 at Res 5, 25 GB of positions. Its positions are
therefore never held whole: ``stream`` cuts its grid into blocks (``kinematics.grid_blocks``),
and each block is composed and tested against the detector's partner index
(``handpinch.detect.blocks``) and then dropped, in ``jobs`` processes
(``handpinch.parallel.map_blocks``). Memory is bounded by the partner index, the masks and one
block per process, not by the grid. The masks do not depend on the blocks, their order or the
number of processes: they are those of the detector run on the whole grid, bit for bit.

The kinematics composes a grid in units of up to 65,536 configurations, so a Res 1 thumb
(Case 4: 39,366 configurations; LEAP: 77,112) is one or two kinematic blocks. The work items
are therefore parts of them (``parts``): each process composes a kinematic block once, keeps
it while its parts come (the pool hands out items in order), and tests one part at a time, so
two processes share even a one-unit grid, and parts small enough for the processes to finish
together cost no more than whole blocks. A detector opts in by saying how small a part may be
(``min_block``, configurations: lateral and tip pinch); any other detector gets its kinematic
blocks whole, of at least ``MIN_BLOCK``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .detect.blocks import BlockDetector, Collector
from .grid import JointGrid
from .hand import Hand
from .kinematics import BYTES_PER_POINT, check_memory, grid_blocks
from .parallel import map_blocks, shared_array

#: Most configurations per block: 48 MB of distal and tip positions.
MAX_BLOCK = 1 << 20
#: Fewest configurations per block, so that per-block costs (a process round trip, the
#: detector's set-up) stay small beside the block's own work; a grid of at most this many runs
#: in one block, here.
MIN_BLOCK = 1 << 13
#: Blocks per process at least, so that processes finish together.
BLOCKS_PER_JOB = 8


def block_size(n: int, jobs: int, min_block: int = MIN_BLOCK) -> int:
    """Configurations per block for a grid of ``n`` over ``jobs`` processes."""
    return int(min(MAX_BLOCK, max(min_block, n // max(1, BLOCKS_PER_JOB * jobs))))


def parts(ranges: tuple[tuple[int, int], ...], size: int) -> list[tuple[int, int, int]]:
    """The kinematic blocks ``ranges`` cut into near-equal parts of at most about ``size``
    configurations: ``(block, start, stop)``, offsets within the block, in grid order."""
    out: list[tuple[int, int, int]] = []
    for i, (lo, hi) in enumerate(ranges):
        n = hi - lo
        cuts = np.linspace(0, n, max(1, -(-n // max(1, size))) + 1).round().astype(int)
        out.extend((i, int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a)
    return out


def mask_bytes(detector: BlockDetector, n: int) -> int:
    """Bytes of the masks ``stream`` keeps for a reference of ``n`` configurations."""
    partner = sum(math.prod(s) for s in detector.partner_shapes.values())
    return detector.reference_rows * n + partner


def stream(
    hand: Hand,
    digit: str,
    grid: JointGrid,
    detector: BlockDetector,
    *,
    jobs: int = 1,
    progress: Callable[[int], None] | None = None,
    memory_limit: int | None = None,
) -> Any:
    """Run ``detector`` over every configuration of ``digit``'s ``grid``, block by block.

    Parameters
    ----------
    hand : the hand.
    digit : the reference digit; its distal joint and tip are composed per block.
    grid : its grid.
    detector : a block detector, partners indexed (``handpinch.detect.blocks.BlockDetector``).
    jobs : processes; 1 runs here.
    progress : called with the number of configurations done so far.
    memory_limit : budget in bytes for the masks (``kinematics.check_memory``).

    Returns
    -------
    The detector's result (``detector.finish``), identical whatever ``jobs`` and the blocks.

    Raises
    ------
    MemoryBudgetError
        Before any work, when the masks alone would not fit.
    """
    d = hand.digit(digit)
    check_memory(mask_bytes(detector, grid.size),
                 f"{d.name} masks of {detector.reference_rows} partner rows over {grid.size:,} configurations",
                 memory_limit)
    least = detector.min_block
    per_block = block_size(grid.size, jobs, MIN_BLOCK if least is None else int(least))
    blocks = grid_blocks(hand, d, grid, frames=[d.distal, d.tip], block_bytes=per_block * 2 * BYTES_PER_POINT)
    items = parts(blocks.ranges, per_block if least is not None else grid.size)
    # Workers write their blocks' reference rows into shared masks: only the partner hits, a
    # few indices, travel back, and this process has nothing to copy while the workers run.
    shared = jobs > 1 and len(items) > 1
    out = Collector(detector, grid.size,
                    reference=shared_array((detector.reference_rows, grid.size), bool) if shared else None)
    # The kinematic block last composed in this process (each worker has its own copy).
    kept: dict[int, dict[str, Any]] = {}

    def task(item: tuple[int, int, int]) -> tuple[tuple[int, int, int], dict[str, np.ndarray]]:
        i, lo, hi = item
        if i not in kept:
            kept.clear()
            kept[i] = blocks.positions(i)
        positions = kept[i]
        hits = detector.block(positions[d.distal][lo:hi], positions[d.tip][lo:hi])
        out.write(blocks.ranges[i][0] + lo, hits.reference)
        return item, hits.partner

    done = 0
    for (_, lo, hi), partner in map_blocks(task, items, jobs=jobs):
        out.add_partner(partner)
        done += hi - lo
        if progress is not None:
            progress(done)
    return out.result()
