"""The chain walk of ``ChainModel`` compiled: frame positions and Jacobians one row at a time.

The converged searches evaluate a digit's chain tens of thousands of times per hand, mostly on
a few hundred rows at a time (one Levenberg-Marquardt iteration of a batch), where numpy's
per-call cost outweighs the arithmetic. Compiled, a row's rotation, translation and motion axes
stay in registers. Every operation is the numpy walk's own in the same order (each entry of a
product of 3x3 matrices summed left to right, Rodrigues' ``P + cos Q + sin S``), and the
cosines and sines come in from numpy, so positions and Jacobians are the same to the last bit
as the numpy walk's (``tests/reference/chain_walk.py``, compared in ``tests/measure``).
"""

from __future__ import annotations

import numpy as np

from ._jit import jit


@jit
def _apply(rot, v, out):
    """``out = rot @ v``, each entry summed left to right."""
    for i in range(3):
        out[i] = rot[i, 0] * v[0] + rot[i, 1] * v[1] + rot[i, 2] * v[2]


@jit
def _compose(rot, m, out):
    """``out = rot @ m``, each entry summed left to right."""
    for i in range(3):
        for j in range(3):
            out[i, j] = rot[i, 0] * m[0, j] + rot[i, 1] * m[1, j] + rot[i, 2] * m[2, j]


@jit
def walk(x, cos, sin, revolute, prismatic, grid_axis, scaling, shift, turn, p_, q_, s_, axis, moves, base,
         frame_link, point, handedness, jacobians, pos, jac):
    """Positions ``pos`` (m, n, 3) and, if ``jacobians``, Jacobians ``jac`` (m, n, 3, k) of the
    ``m`` frames at ``n`` rows.

    ``x``, ``cos``, ``sin`` (n, L): each link's joint value and, for a revolute one, its cosine
    and sine. Per link: whether it is ``revolute`` or ``prismatic`` (neither: fixed);
    ``grid_axis`` and ``scaling`` of its grid joint; ``shift`` (3,) and ``turn`` (3, 3): its
    placement (a fixed link's whole placement at its value); the Rodrigues terms ``p_``, ``q_``,
    ``s_`` (3, 3) of a revolute one; its unit ``axis``; ``moves``: whether it contributes to a
    Jacobian. ``base`` (3, 4): the chain's placement in the hand
    frame. Per frame: ``frame_link`` (the link it hangs from) and ``point`` (3,) in that link.
    """
    n, n_links = x.shape
    m = frame_link.shape[0]
    last = -1
    for f in range(m):
        last = max(last, frame_link[f])
    rot, nxt, motion = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    trans, v, b = np.empty(3), np.empty(3), np.empty(3)
    a_axes, origins = np.empty((n_links, 3)), np.empty((n_links, 3))
    which = np.empty(n_links, dtype=np.int64)
    for r in range(n):
        rot[:, :] = base[:, :3]
        trans[:] = base[:, 3]
        n_moves = 0
        for link in range(last + 1):
            _apply(rot, shift[link], v)
            for i in range(3):
                trans[i] = trans[i] + v[i]
            if revolute[link]:
                c, s = cos[r, link], sin[r, link]
                for i in range(3):
                    for j in range(3):
                        motion[i, j] = p_[link, i, j] + c * q_[link, i, j] + s * s_[link, i, j]
                _compose(rot, motion, nxt)
            else:
                _compose(rot, turn[link], nxt)
            rot[:, :] = nxt
            if prismatic[link]:
                _apply(rot, axis[link], v)
                for i in range(3):
                    trans[i] = trans[i] + x[r, link] * v[i]
            if jacobians and moves[link]:
                _apply(rot, axis[link], a_axes[n_moves])
                origins[n_moves] = trans
                which[n_moves] = link
                n_moves += 1
            for f in range(m):
                if frame_link[f] != link:
                    continue
                _apply(rot, point[f], v)
                for i in range(3):
                    pos[f, r, i] = trans[i] + v[i]
                if not jacobians:
                    continue
                jac[f, r] = 0.0
                for mv in range(n_moves):
                    lk, a = which[mv], a_axes[mv]
                    col, k = grid_axis[lk], scaling[lk]
                    if prismatic[lk]:
                        for i in range(3):
                            jac[f, r, i, col] = jac[f, r, i, col] + k * a[i]
                        continue
                    for i in range(3):
                        b[i] = pos[f, r, i] - origins[mv, i]
                    jac[f, r, 0, col] = jac[f, r, 0, col] + k * (handedness * (a[1] * b[2] - a[2] * b[1]))
                    jac[f, r, 1, col] = jac[f, r, 1, col] + k * (handedness * (a[2] * b[0] - a[0] * b[2]))
                    jac[f, r, 2, col] = jac[f, r, 2, col] + k * (handedness * (a[0] * b[1] - a[1] * b[0]))
