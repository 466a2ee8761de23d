"""Phalanx points of the paper's four hands for the lateral- and tip-pinch benchmarks.

A stand-alone numpy forward kinematics following ``docs/paper-notes.md``: modified DH
``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)``, finger bases at
``(0, -k * 0.18, 0.55)`` with ``a_1 = d_2 = 0``, joint grids ``numpy.linspace(lo, hi, n)`` with
the endpoints included, configurations in C order over the actuated joints (root to tip).
Positions are in the hand frame, in hand lengths.
"""

from __future__ import annotations

import math

import numpy as np

PI = math.pi
FINGERS = ("index", "middle", "ring", "little")

#: Samples per joint by range width in degrees, at Res 1 / 2 / 3 (Section 5.2).
_SAMPLES = {40: (4, 8, 13), 60: (6, 12, 20), 90: (9, 18, 30), 130: (11, 22, 33)}

_AA = (-PI / 6, PI / 6)
_FE = (-PI / 2, 0.0)
_MCP = (-PI / 2, 2 * PI / 9)
_CMC = (0.0, PI / 2)

# Rows (alpha_{i-1}, a_{i-1}, d_i, theta_i); a (lo, hi) theta marks an actuated joint.
_FINGER = {
    3: [(PI / 2, 0.0, 0.0, PI / 2), (PI / 2, 0.0, 0.0, _AA), (-PI / 2, 0.0, 0.0, _MCP),
        (0.0, 0.23, 0.0, _FE), (0.0, 0.22, 0.0, 0.0)],
    4: [(PI / 2, 0.0, 0.0, PI / 2), (PI / 2, 0.0, 0.0, _AA), (-PI / 2, 0.0, 0.0, _MCP),
        (0.0, 0.23, 0.0, _FE), (0.0, 0.12, 0.0, _FE), (0.0, 0.10, 0.0, 0.0)],
}
_THUMB = {
    4: [(0.0, 0.1, 0.0, _CMC), (-PI / 2, 0.1, 0.0, _FE), (PI / 2, 0.24, 0.0, _FE),
        (0.0, 0.16, 0.0, _FE), (0.0, 0.11, 0.0, 0.0)],
    5: [(0.0, 0.1, 0.0, _CMC), (-PI / 2, 0.1, 0.0, _FE), (PI / 2, 0.24, 0.0, PI / 2),
        (PI / 2, 0.0, 0.0, _AA), (-PI / 2, 0.0, 0.0, -PI / 2), (-PI / 2, 0.0, 0.0, _FE),
        (0.0, 0.16, 0.0, _FE), (0.0, 0.11, 0.0, 0.0)],
}

#: Case -> (finger DoF, thumb DoF), Table 2.
CASES = {1: (3, 4), 2: (3, 5), 3: (4, 4), 4: (4, 5)}

#: The finger MCP flexion range inferred for tip pinch (paper-notes.md, Algorithm 3).
TIP_MCP = (-PI / 2, 0.0)


def samples(lo: float, hi: float, res: int) -> np.ndarray:
    """Joint samples of a range at resolution ``res`` (1, 2 or 3), endpoints included."""
    return np.linspace(lo, hi, _SAMPLES[round(math.degrees(hi - lo))][res - 1])


def _dh(alpha: float, a: float, d: float, theta: np.ndarray) -> np.ndarray:
    """Modified-DH transforms, shape (n, 4, 4), for the angles ``theta`` (n,)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    ct, st = np.cos(theta), np.sin(theta)
    T = np.zeros((theta.size, 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 3] = ct, -st, a
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2], T[:, 1, 3] = st * ca, ct * ca, -sa, -sa * d
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2], T[:, 2, 3] = st * sa, ct * sa, ca, ca * d
    T[:, 3, 3] = 1.0
    return T


def frame_origins(rows: list, base: np.ndarray, res: int) -> np.ndarray:
    """Origins of every DH frame over the joint grid, shape (N, len(rows), 3).

    The grid is expanded joint by joint, so configuration order is C order over the actuated
    joints, root to tip; frame ``j`` of the result is the origin of row ``j + 1``.
    """
    T = base[None]
    origins: list[np.ndarray] = []
    for alpha, a, d, theta in rows:
        th = samples(*theta, res) if isinstance(theta, tuple) else np.array([float(theta)])
        T = (T[:, None] @ _dh(alpha, a, d, th)[None]).reshape(-1, 4, 4)
        origins = [np.repeat(o, th.size, axis=0) for o in origins]
        origins.append(T[:, :3, 3])
    return np.stack(origins, axis=1)


def _distal_tip(rows: list, origins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    last = max(j for j, r in enumerate(rows) if isinstance(r[3], tuple))
    return origins[:, last].copy(), origins[:, -1].copy()


def finger_rows(dof: int, mcp: tuple[float, float] | None = None) -> list:
    """DH rows of a 3- or 4-DoF finger, optionally with another MCP flexion range."""
    rows = list(_FINGER[dof])
    if mcp is not None:
        rows[2] = rows[2][:3] + (mcp,)
    return rows


def _base(k: int) -> np.ndarray:
    base = np.eye(4)
    base[:3, 3] = (0.0, -k * 0.18, 0.55)
    return base


def finger_points(k: int, dof: int, res: int = 1,
                  mcp: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distal joint and tip (N, 3) of finger ``k`` (0 index .. 3 little)."""
    rows = finger_rows(dof, mcp)
    return _distal_tip(rows, frame_origins(rows, _base(k), res))


def index_phalanx_points(dof: int, res: int = 1) -> np.ndarray:
    """Knuckle, PIP, (DIP,) tip of the index finger, shape (M, 3 or 4, 3)."""
    rows = finger_rows(dof)
    origins = frame_origins(rows, _base(0), res)
    return origins[:, 2:].copy()  # rows 3 (MCP F/E, at the knuckle), 4 (PIP), 5 (DIP), tip


def thumb_points(dof: int, res: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Thumb distal joint and tip (N, 3); its base is the hand frame origin."""
    rows = _THUMB[dof]
    return _distal_tip(rows, frame_origins(rows, np.eye(4), res))


def tip_inputs(case: int, res: int = 1, restrict_mcp: bool = True):
    """``(thumb (distal, tip), {finger: (distal, tip)})`` for tip pinch in a paper case.

    With ``restrict_mcp`` the finger MCP flexion runs over ``TIP_MCP`` (the inferred tip-pinch
    setting); the paper's denominators stay the full finger grid sizes either way.
    """
    fdof, tdof = CASES[case]
    mcp = TIP_MCP if restrict_mcp else None
    fingers = {name: finger_points(k, fdof, res, mcp) for k, name in enumerate(FINGERS)}
    return thumb_points(tdof, res), fingers


def lateral_inputs(case: int, res: int = 1):
    """``(thumb (distal, tip), index phalanx points (M, P, 3))`` for lateral pinch."""
    fdof, tdof = CASES[case]
    return thumb_points(tdof, res), index_phalanx_points(fdof, res)


def grid_size(rows: list, res: int = 1) -> int:
    """Number of configurations of a chain's joint grid."""
    return math.prod(samples(*r[3], res).size for r in rows if isinstance(r[3], tuple))
