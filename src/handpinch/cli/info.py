"""``handpinch info``: what was detected in a hand, and the size of its grids."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable

from ..couplings import sharing
from ..grid import JointGrid
from ..hand import Hand
from .common import check_output_file, check_step, grids_from, load_from_args


def info_dict(hand: Hand, grids: dict[str, JointGrid], resolution: str, step: float | None) -> dict:
    """What ``handpinch info --json`` prints.

    Each joint lists the other digits whose grid shares it (a cross-branch driver), and each
    digit the joints on its chain that follow another (``driven``).
    """
    shared = sharing({name: d.joints for name, d in hand.digits.items()})
    return {
        "hand": {
            "name": hand.name,
            "source": str(hand.source) if hand.source else None,
            "hand_length": hand.hand_length,
            "world_from_hand": hand.world_from_hand.tolist(),
            "handedness": hand.handedness,
            "mirrored": hand.mirrored,
        },
        "grid": {"resolution": None if step else resolution, "step_deg": step},
        "digits": {
            name: {
                "joints": [{**j, "unit": u, "shared_with": list(shared[name].get(j["joint"], ()))}
                           for j, u in zip(grids[name].describe(), d.units or ("rad",) * d.dof, strict=True)],
                "driven": [{"joint": f, "driver": dr, "multiplier": m, "offset": o}
                           for f, (dr, m, o) in d.driven.items()],
                "distal": d.distal,
                "tip": d.tip,
                "points": list(d.points),
                "samples": grids[name].size,
            }
            for name, d in hand.digits.items()
        },
    }


def _vec(v: Iterable[float]) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"


def _print_text(hand: Hand, info: dict, grid_name: str) -> None:
    print(f"hand {hand.name}  (HL = {hand.hand_length:g} in model units, grid {grid_name})")
    if hand.source:
        print(f"  source {hand.source}")
    axes = hand.world_from_hand[:3, :3]
    print(f"  hand frame in the model's world: x_o {_vec(axes[:, 0])}  y_o {_vec(axes[:, 1])}  "
          f"z_o {_vec(axes[:, 2])}  origin {_vec(hand.world_from_hand[:3, 3])}")
    print(f"  handedness: {hand.handedness}{' (evaluated mirrored)' if hand.mirrored else ''}")
    for name, digit in info["digits"].items():
        print(f"  {name:<7} {digit['samples']:>12,} configurations   tip {digit['tip']}, distal {digit['distal']}")
        for j in digit["joints"]:
            shared = f"  shared with {', '.join(j['shared_with'])}" if j["shared_with"] else ""
            print(f"          {j['joint']:<28} [{j['lower']:+.4f}, {j['upper']:+.4f}] {j['unit']:<3}  "
                  f"{j['samples']:>3} samples{shared}")
        for c in digit["driven"]:
            print(f"          {c['joint']:<28} driven by {c['driver']} "
                  f"(x {float(c['multiplier'])} + {float(c['offset'])})")


def run(args: argparse.Namespace) -> int:
    """Print the hand's digits, joints, ranges and grid sizes (text or ``--json``)."""
    check_step(args.step)
    spec_out = check_output_file("--write-spec", args.write_spec)
    hand = load_from_args(args)
    grids = grids_from(hand, args)
    if spec_out is not None:
        from ..spec import write_spec

        assert hand.spec is not None, "load_hand always resolves the spec"
        spec_out.parent.mkdir(parents=True, exist_ok=True)  # as evaluate --out makes its folder
        write_spec(hand.spec, spec_out)
        print(f"wrote {spec_out}", file=sys.stderr)
    info = info_dict(hand, grids, args.res, args.step)
    if args.json:
        json.dump(info, sys.stdout, indent=2)
        print()
        return 0
    _print_text(hand, info, f"step {args.step:g} deg" if args.step else args.res)
    return 0
