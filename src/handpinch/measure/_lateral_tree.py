"""A bounding-volume hierarchy over the partner's segments, so that the lateral screen
(``_lateral_screen.screen_pairs``) skips whole groups of nodes a sample cannot pair with.

Late in a node pass most (sample, span) pairs are decided, and the few spans still open at a
sample lie in a thin shell of distances that most partner segments miss. The screen tests each
node against that shell; the tree tests groups of nodes, compact in both end points, with the
same test on bounds that hold for every member: the least and greatest x and y of its members'
end points, and a ball around its midpoints whose radius ``R`` covers each member's midpoint
distance plus half length. A member passing the node test passes its group's (the x and y bounds
are exact, the distance moves by at most ``R`` with a rounding margin), so pruning by the tree
drops only pairs the node test would drop: the pairs found, and their order, are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ._lateral_polygon import Segs

LEAF = 64  # nodes per leaf at most


@dataclass(frozen=True)
class Tree:
    """The hierarchy in depth-first order (node 0 the root)."""

    child: np.ndarray  # (T, 2) the two children, -1 at a leaf
    bound: np.ndarray  # (T, 8) x low, x high, y low, y high, centre (3), radius
    leaf: np.ndarray  # (T,) the leaf's number, -1 for an inner node
    member_leaf: np.ndarray  # (U,) the leaf of each node
    slack: float  # rounding margin of the distance bound, model units

    @property
    def leaves(self) -> int:
        return int(self.leaf.max(initial=-1)) + 1


def build(nodes: Segs, leaf_size: int = LEAF) -> Tree:
    """The :class:`Tree` of ``nodes``: scipy's k-d tree of their end points (six coordinates),
    down to ``leaf_size`` nodes a leaf, with each group's bounds over its members."""
    mid, half, xlo, xhi, ylo, yhi = nodes.screen()
    feats = np.concatenate([nodes.p0, nodes.p1], axis=1)
    kd = cKDTree(feats, leafsize=leaf_size)
    # Depth-first numbering: a group's children come after it. A group's members are
    # kd.indices[start:end].
    child: list[list[int]] = []
    span: list[tuple[int, int]] = []
    stack = [(kd.tree, -1, 0)]
    while stack:
        node, parent, side = stack.pop()
        t = len(child)
        if parent >= 0:
            child[parent][side] = t
        child.append([-1, -1])
        span.append((node.start_idx, node.end_idx))
        if node.split_dim != -1:
            stack.append((node.greater, t, 1))
            stack.append((node.lesser, t, 0))
    child_a = np.asarray(child, dtype=np.int64)
    start, end = np.asarray(span, dtype=np.int64).T
    is_leaf = child_a[:, 0] < 0
    leaf = np.full(child_a.shape[0], -1, dtype=np.int64)
    at = np.flatnonzero(is_leaf)
    at = at[np.argsort(start[at])]  # leaves in the order of their members
    leaf[at] = np.arange(at.size)
    members = kd.indices
    member_leaf = np.empty(mid.shape[0], dtype=np.int64)
    member_leaf[members] = np.repeat(np.arange(at.size), end[at] - start[at])
    # Every group's members, one group after another (a member once per group holding it).
    size = end - start
    owner = np.repeat(np.arange(start.size), size)
    m = members[np.repeat(start, size) + np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)]
    cut = np.cumsum(size) - size
    mm = np.ascontiguousarray(mid.T)[:, m]  # (3, members of every group), rows for reduceat
    centre = (np.minimum.reduceat(mm, cut, axis=1) + np.maximum.reduceat(mm, cut, axis=1)) / 2
    mm -= centre[:, owner]
    reach = np.sqrt(mm[0] * mm[0] + mm[1] * mm[1] + mm[2] * mm[2]) + half[m]
    bound = np.column_stack([np.minimum.reduceat(xlo[m], cut), np.maximum.reduceat(xhi[m], cut),
                             np.minimum.reduceat(ylo[m], cut), np.maximum.reduceat(yhi[m], cut),
                             centre.T, np.maximum.reduceat(reach, cut)])
    scale = float(np.max(np.abs(feats), initial=0.0))
    return Tree(child_a, bound, leaf, member_leaf, 1e-12 * (1.0 + scale))


def gather(mid: np.ndarray, half: np.ndarray, box: np.ndarray) -> np.ndarray:
    """(n, 8) each segment's x low, x high, y low, y high, midpoint and half length: what the
    compiled screen reads per node (taken in the order the nodes are visited, it is read in
    sequence)."""
    return np.column_stack([box.T, mid, half])
