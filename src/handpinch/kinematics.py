"""Frame positions of a digit over its whole joint grid, in the hand frame.

A digit is a serial chain and its grid is a Cartesian product, so a joint's placement depends
only on the grid axes of the joints up to it: placements are composed level by level over the
grid with a few large matrix products written straight into the output (``_composition``), and
only the requested frames are ever materialised at full grid size. Pinocchio's model is the
source of truth for every joint placement, axis, mimic relation and frame placement; the tests
compare against ``pin.framesForwardKinematics`` one configuration at a time. For a left hand the
hand frame is the mirror of a right-handed one (``Hand.mirrored``), so positions are those of
the right hand it mirrors; ``hand.world_from_hand`` maps them back onto the left model.
"""

from __future__ import annotations

import mmap
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ._composition import Plan, attach, chain, placements
from .couplings import set_followers
from .errors import MemoryBudgetError, OptionError
from .grid import JointGrid
from .hand import Digit, Hand

#: Output bytes per configuration and frame (3 float64).
BYTES_PER_POINT = 3 * 8
#: Default output per block of ``iter_blocks``, all frames together.
BLOCK_BYTES = 8 * 2**20
# Outputs at least this large get their own small-page mapping (see ``_empty_points``).
_OWN_MAPPING_BYTES = 64 * 2**20


@dataclass(frozen=True)
class DigitSamples:
    """Positions of frames of one digit over its grid, in the hand frame.

    Attributes
    ----------
    digit : digit name; grid : the JointGrid sampled.
    positions : frame name -> (N, 3) float64, configurations in the grid's flat (C) order.
    distal_frame, tip_frame, point_frames : which entries are the distal joint, the tip and the
        phalanx points.
    """

    digit: str
    grid: JointGrid
    positions: dict[str, np.ndarray]
    distal_frame: str
    tip_frame: str
    point_frames: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of configurations."""
        return self.grid.size

    @property
    def distal(self) -> np.ndarray:
        """Distal-joint positions, (N, 3)."""
        return self.positions[self.distal_frame]

    @property
    def tip(self) -> np.ndarray:
        """Fingertip positions, (N, 3)."""
        return self.positions[self.tip_frame]

    def phalanx_points(self) -> np.ndarray:
        """Phalanx points root to tip stacked as (N, P, 3) (a copy)."""
        return np.stack([self.positions[f] for f in self.point_frames], axis=1)


def estimate_bytes(grid: JointGrid, n_frames: int) -> int:
    """Bytes of output that sampling ``n_frames`` frames over ``grid`` allocates."""
    return grid.size * n_frames * BYTES_PER_POINT


def available_memory() -> int:
    """Bytes of memory available to this process now (MemAvailable, or physical memory)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(n) < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.2f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def memory_budget() -> int:
    """Bytes an evaluation may allocate: ``HANDPINCH_MEMORY_LIMIT`` (bytes) if set, else 80 % of
    the memory available now.

    Raises
    ------
    OptionError
        When ``HANDPINCH_MEMORY_LIMIT`` is not a number.
    """
    env = os.environ.get("HANDPINCH_MEMORY_LIMIT")
    try:
        return int(float(env)) if env else int(0.8 * available_memory())
    except ValueError:
        raise OptionError("HANDPINCH_MEMORY_LIMIT", f"expected a number of bytes, got {env!r}") from None


def check_memory(nbytes: int, what: str, limit: int | None = None) -> None:
    """Refuse an allocation that would not fit, before making it.

    Parameters
    ----------
    nbytes : bytes the request needs.
    what : what is being allocated, for the message.
    limit : budget in bytes; default ``memory_budget()``.

    Raises
    ------
    MemoryBudgetError
        With the size needed, the budget, and what to do instead.
    """
    if limit is None:
        limit = memory_budget()
    if nbytes > limit:
        raise MemoryBudgetError(
            f"{what} needs {_format_bytes(nbytes)} but only {_format_bytes(limit)} may be used; "
            "use a coarser grid (--res res1/res2 or a larger step), fewer frames, "
            "stream it block by block with handpinch.kinematics.iter_blocks, "
            "or raise the budget with HANDPINCH_MEMORY_LIMIT (bytes)"
        )


def sample_digit(
    hand: Hand,
    digit: str | Digit,
    grid: JointGrid | None = None,
    *,
    resolution: str = "res1",
    frames: Sequence[str] | None = None,
    memory_limit: int | None = None,
) -> DigitSamples:
    """Positions of a digit's frames over its whole grid, in the hand frame.

    Parameters
    ----------
    hand : the hand.
    digit : digit name or Digit.
    grid : the grid; default ``JointGrid.for_digit(digit, resolution)``.
    frames : frames to compute; default the distal joint, the tip and the phalanx points.
    memory_limit : budget in bytes for the output (see ``check_memory``).

    Raises
    ------
    MemoryBudgetError
        Before allocating, when the output would not fit.
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    grid = grid if grid is not None else JointGrid.for_digit(d, resolution)
    names = _frame_list(d, frames)
    what = f"{d.name} positions of {len(names)} frames over {grid.size:,} configurations"
    check_memory(estimate_bytes(grid, len(names)), what, memory_limit)
    plan = Plan.build(hand, d, grid, names)
    out = {name: _empty_points(grid.size) for name in names}
    for start, stop, sel in plan.units():
        plan.fill(sel, [out[name][start:stop] for name in names])
    return DigitSamples(d.name, grid, out, d.distal, d.tip, d.points)


@dataclass(frozen=True)
class GridBlocks:
    """A digit's grid cut into blocks of contiguous configurations, each computable on its own.

    Attributes
    ----------
    frames : the frames each block holds, in order.
    ranges : per block, its flat configuration range ``(start, stop)``, consecutive from 0.
    """

    frames: tuple[str, ...]
    ranges: tuple[tuple[int, int], ...]
    _plan: Plan
    _units: tuple[tuple[tuple[int, int, tuple[slice, ...]], ...], ...]

    def __len__(self) -> int:
        return len(self.ranges)

    def positions(self, i: int) -> dict[str, np.ndarray]:
        """Frame positions of block ``i``: ``frame -> (stop - start, 3)``, new arrays, identical
        to the last bit to the same rows of ``sample_digit``."""
        start, stop = self.ranges[i]
        block = [np.empty((stop - start, 3)) for _ in self.frames]
        for lo, hi, sel in self._units[i]:
            self._plan.fill(sel, [b[lo - start : hi - start] for b in block])
        return dict(zip(self.frames, block, strict=True))


def grid_blocks(
    hand: Hand,
    digit: str | Digit,
    grid: JointGrid,
    *,
    frames: Sequence[str] | None = None,
    block_bytes: int = BLOCK_BYTES,
) -> GridBlocks:
    """Cut a digit's grid into blocks of about ``block_bytes`` of output, all frames together.

    A block holds at least one unit of work (up to 65,536 configurations), so smaller values
    give blocks of one unit. Nothing is computed until ``GridBlocks.positions`` is called.
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    names = _frame_list(d, frames)
    plan = Plan.build(hand, d, grid, names)
    target = max(1, block_bytes // (BYTES_PER_POINT * max(1, len(names))))
    groups: list[tuple[tuple[int, int, tuple[slice, ...]], ...]] = []
    group: list[tuple[int, int, tuple[slice, ...]]] = []
    for unit in plan.units():
        if group and unit[1] - group[0][0] > target:
            groups.append(tuple(group))
            group = []
        group.append(unit)
    if group:
        groups.append(tuple(group))
    ranges = tuple((g[0][0], g[-1][1]) for g in groups)
    return GridBlocks(tuple(names), ranges, plan, tuple(groups))


def iter_blocks(
    hand: Hand,
    digit: str | Digit,
    grid: JointGrid,
    *,
    frames: Sequence[str] | None = None,
    block_bytes: int = BLOCK_BYTES,
    progress: Callable[[int], None] | None = None,
) -> Iterator[tuple[int, int, dict[str, np.ndarray]]]:
    """Frame positions over a grid, block by block, so any grid size fits in memory.

    Parameters
    ----------
    hand, digit, grid, frames : as for ``sample_digit``.
    block_bytes : output per block, all frames together (see ``grid_blocks``).
    progress : called with the number of configurations done after each block.

    Yields
    ------
    start, stop, positions : flat index range and ``frame -> (stop - start, 3)`` arrays (new
        arrays for every block, so they may be kept). Values are identical to the last bit to
        those of ``sample_digit``, whatever the block size.
    """
    blocks = grid_blocks(hand, digit, grid, frames=frames, block_bytes=block_bytes)
    for i, (start, stop) in enumerate(blocks.ranges):
        yield start, stop, blocks.positions(i)
        if progress is not None:
            progress(stop)


def frame_positions(
    hand: Hand, digit: str | Digit, angles: np.ndarray, frames: Sequence[str] | None = None
) -> dict[str, np.ndarray]:
    """Frame positions (hand frame) at explicit joint values ``angles`` of shape (n, k)."""
    d = hand.digit(digit) if isinstance(digit, str) else digit
    a = np.atleast_2d(np.asarray(angles, dtype=float))
    names = _frame_list(d, frames)
    if a.ndim != 2 or a.shape[1] != d.dof:
        raise OptionError("angles", f"digit {d.name} has {d.dof} joints, got angles of shape {a.shape}")
    base, links = chain(hand, d, d.joints)
    attached = [attach(hand, links, name) for name in names]
    n = a.shape[0]
    state = np.broadcast_to(base, (n, 3, 4))
    out: list[np.ndarray] = [np.empty(0)] * len(names)
    for k, link in enumerate(links[: max((kk for kk, _ in attached), default=-1) + 1]):
        x = a[:, link.grid_axis] if link.grid_axis is not None else np.zeros(n)
        q = link.scaling * x + link.offset
        local = placements(link, q)
        for i, (kk, point) in enumerate(attached):
            if kk == k:
                out[i] = np.matmul(state, local @ point)[..., 0]
        state = np.matmul(state, local)
    return dict(zip(names, out, strict=True))


def configuration(
    hand: Hand, digit: str | Digit, angles: np.ndarray, q: np.ndarray | None = None
) -> np.ndarray:
    """A full Pinocchio configuration with the digit's joints set to ``angles`` (shape (k,)).

    Other joints keep their value in ``q`` (default ``hand.q0``); mimic joints follow in
    Pinocchio itself. Continuous joints (nq = 2) are set as (cos, sin).
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    q = (hand.q0 if q is None else q).copy()
    for name, value in zip(d.joints, np.asarray(angles, dtype=float), strict=True):
        joint = hand.model.joints[hand.model.getJointId(name)]
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            q[joint.idx_q] = value
    return set_followers(hand.model, hand.couplings, q)


def _empty_points(n: int) -> np.ndarray:
    """An uninitialised (n, 3) float64 array, on small pages when it is large.

    numpy asks the kernel for transparent huge pages for large arrays. On virtual machines that
    hand free memory back to the host in huge-page blocks, first touching such pages was
    measured to take 1-3 s for 0.8 GB, against a steady 0.3 s on small pages; the cost with
    small pages elsewhere is a few tenths of a second per GB at most.
    """
    nbytes = n * BYTES_PER_POINT
    if nbytes < _OWN_MAPPING_BYTES or not hasattr(mmap, "MADV_NOHUGEPAGE"):
        return np.empty((n, 3))
    buf = mmap.mmap(-1, nbytes)  # anonymous, unmapped when the array is freed
    buf.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(buf, dtype=np.float64).reshape(n, 3)


def _frame_list(d: Digit, frames: Sequence[str] | None) -> list[str]:
    if frames is None:
        frames = (d.distal, d.tip, *d.points)
    return list(dict.fromkeys(frames))  # unique, order kept
