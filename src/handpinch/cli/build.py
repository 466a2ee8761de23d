"""``handpinch build``: regenerate the paper's URDFs from the xacro macros."""

from __future__ import annotations

import argparse

from .common import check_output_folder


def run(args: argparse.Namespace) -> int:
    """Write ``case1..4.urdf`` to ``--out`` (default: the shipped ``urdf/``) and list them."""
    from ..build import build_cases

    check_output_folder("--out", args.out)
    for path in build_cases(args.out):
        print(path)
    return 0
