"""A reference digit's grid streamed block by block through a block detector, on the local cores.

The reference digit (the thumb, or the index for no-thumb pinch) usually has by far the largest
grid: 518 million configurations for Case 4 at Res 5, 25 GB of positions. Its positions are
therefore never held whole: ``stream`` cuts its grid into blocks (``kinematics.grid_blocks``),
and each block is composed and tested against the detector's partner index
(``handpinch.detect.blocks``) and then dropped, in ``jobs`` processes
(``handpinch.parallel.map_blocks``). Memory is bounded by the partner index, the masks and one
block per process, not by the grid. The masks do not depend on the blocks, their order or the
number of processes: they are those of the detector run on the whole grid, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from .detect.blocks import BlockDetector, BlockHits, Collector
from .grid import JointGrid
from .hand import Hand
from .kinematics import BYTES_PER_POINT, check_memory, grid_blocks
from .parallel import map_blocks

#: Most configurations per block: 48 MB of distal and tip positions.
MAX_BLOCK = 1 << 20
#: Fewest configurations per block, so that per-block costs (a process round trip, the
#: detector's set-up) stay small beside the block's own work; a grid of at most this many runs
#: in one block, here.
MIN_BLOCK = 1 << 13
#: Blocks per process at least, so that processes finish together.
BLOCKS_PER_JOB = 8


def block_size(n: int, jobs: int) -> int:
    """Configurations per block for a grid of ``n`` over ``jobs`` processes."""
    return int(min(MAX_BLOCK, max(MIN_BLOCK, n // max(1, BLOCKS_PER_JOB * jobs))))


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
    per_block = block_size(grid.size, jobs)
    blocks = grid_blocks(hand, d, grid, frames=[d.distal, d.tip], block_bytes=per_block * 2 * BYTES_PER_POINT)
    out = Collector(detector, grid.size)

    def task(i: int) -> tuple[int, BlockHits]:
        positions = blocks.positions(i)
        return i, detector.block(positions[d.distal], positions[d.tip])

    done = 0
    for i, hits in map_blocks(task, range(len(blocks)), jobs=jobs):
        start, stop = blocks.ranges[i]
        out.add(start, hits)
        done += stop - start
        if progress is not None:
            progress(done)
    return out.result()
