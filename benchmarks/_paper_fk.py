"""Distal-joint and fingertip positions of the paper's four hands, by plain modified-DH products.

A stand-alone numpy forward kinematics for the benchmarks, following ``docs/paper-notes.md``:
``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)``, finger bases at
``(0, -k * 0.18, 0.55)`` with ``a_1 = d_2 = 0``, joint grids ``numpy.linspace(lo, hi, n)`` with the
endpoints included. Configurations are in C order over the joints, root to tip.
"""

from __future__ import annotations

import math

import numpy as np

PI = math.pi
FINGERS = ("index", "middle", "ring", "little")

#: Samples per joint by range width (degrees) and resolution (Section 5.2).
_SAMPLES = {60: (6, 12, 20), 90: (9, 18, 30), 130: (11, 22, 33)}

_AA = (-PI / 6, PI / 6)
_FE = (-PI / 2, 0.0)
_MCP = (-PI / 2, 2 * PI / 9)
_CMC = (0.0, PI / 2)

# Rows (alpha_{i-1}, a_{i-1}, d_i, theta_i); theta is a (lo, hi) range for an actuated joint.
_FINGER_3 = [(PI / 2, 0.0, 0.0, PI / 2), (PI / 2, 0.0, 0.0, _AA), (-PI / 2, 0.0, 0.0, _MCP),
             (0.0, 0.23, 0.0, _FE), (0.0, 0.22, 0.0, 0.0)]
_FINGER_4 = [(PI / 2, 0.0, 0.0, PI / 2), (PI / 2, 0.0, 0.0, _AA), (-PI / 2, 0.0, 0.0, _MCP),
             (0.0, 0.23, 0.0, _FE), (0.0, 0.12, 0.0, _FE), (0.0, 0.10, 0.0, 0.0)]
_THUMB_4 = [(0.0, 0.1, 0.0, _CMC), (-PI / 2, 0.1, 0.0, _FE), (PI / 2, 0.24, 0.0, _FE),
            (0.0, 0.16, 0.0, _FE), (0.0, 0.11, 0.0, 0.0)]
_THUMB_5 = [(0.0, 0.1, 0.0, _CMC), (-PI / 2, 0.1, 0.0, _FE), (PI / 2, 0.24, 0.0, PI / 2),
            (PI / 2, 0.0, 0.0, _AA), (-PI / 2, 0.0, 0.0, -PI / 2), (-PI / 2, 0.0, 0.0, _FE),
            (0.0, 0.16, 0.0, _FE), (0.0, 0.11, 0.0, 0.0)]

#: Case -> (finger DoF, thumb DoF), Table 2.
CASES = {1: (3, 4), 2: (3, 5), 3: (4, 4), 4: (4, 5)}


def samples(lo: float, hi: float, res: int) -> np.ndarray:
    """Joint samples of a range at resolution ``res`` (1, 2 or 3), endpoints included."""
    width = round(math.degrees(hi - lo))
    return np.linspace(lo, hi, _SAMPLES[width][res - 1])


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


def chain_points(rows: list, base: np.ndarray, res: int) -> tuple[np.ndarray, np.ndarray]:
    """Distal-joint and tip positions over the Cartesian product of the actuated joints.

    The distal joint is the origin of the last actuated frame, which does not depend on that
    joint's angle; so the prefix is expanded over every joint but the last, and the tip over the
    last joint is one small product per prefix (keeps memory at O(N * 3)).
    """
    actuated = [i for i, r in enumerate(rows) if isinstance(r[3], tuple)]
    last = actuated[-1]
    T = base[None]
    for alpha, a, d, theta in rows[:last]:
        th = samples(*theta, res) if isinstance(theta, tuple) else np.array([theta])
        T = (T[:, None] @ _dh(alpha, a, d, th)[None]).reshape(-1, 4, 4)
    tail = np.array([0.0, 0.0, 0.0, 1.0])
    for alpha, a, d, theta in reversed(rows[last + 1:]):
        tail = _dh(alpha, a, d, np.array([theta]))[0] @ tail
    alpha, a, d, theta = rows[last]
    th = samples(*theta, res)
    A = _dh(alpha, a, d, th)
    distal = (T @ A[0])[:, :3, 3]
    local = A @ tail  # (n_last, 4): tip in the frame before the last joint
    tip = np.einsum("kij,nj->kni", T[:, :3, :], local)
    return np.repeat(distal, th.size, axis=0), tip.reshape(-1, 3)


def finger_points(k: int, dof: int, res: int) -> tuple[np.ndarray, np.ndarray]:
    """Finger ``k`` (0 index .. 3 little) with 3 or 4 DoF."""
    base = np.eye(4)
    base[:3, 3] = (0.0, -k * 0.18, 0.55)
    return chain_points(_FINGER_3 if dof == 3 else _FINGER_4, base, res)


def thumb_points(dof: int, res: int) -> tuple[np.ndarray, np.ndarray]:
    """Thumb with 4 or 5 DoF; its base is the hand frame origin."""
    return chain_points(_THUMB_4 if dof == 4 else _THUMB_5, np.eye(4), res)


def case_points(case: int, res: int) -> tuple[tuple[np.ndarray, np.ndarray], dict]:
    """``(thumb (distal, tip), {finger: (distal, tip)})`` for a paper case at a resolution."""
    fdof, tdof = CASES[case]
    fingers = {name: finger_points(k, fdof, res) for k, name in enumerate(FINGERS)}
    return thumb_points(tdof, res), fingers
