"""Tiny sweeps over xacro/hand.xacro shared by the sweep tests (coarse grids: seconds, not minutes)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[2]
XACRO = ROOT / "xacro" / "hand.xacro"

#: Six candidates of Case 4 at a 20 degree step: long enough to interrupt, short enough to rerun.
SIX = f"""
model: {XACRO}
args: {{finger_dof: 4, thumb_dof: 5}}
parameters:
  finger_a3: {{values: [0.20, 0.23, 0.26]}}
  thumb_a2: {{range: [0.22, 0.26], samples: 2}}
evaluate: {{pinches: [alignment, tip], step: 20}}
objectives:
  align: {{pinch: alignment, digit: fingers}}
  tip_half: {{pinch: tip, digit: thumb, span: 0.5}}
"""


def env() -> dict[str, str]:
    """The environment of a subprocess that imports this checkout's handpinch."""
    path = os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))
    return {**os.environ, "PYTHONPATH": path, "PYTHONUNBUFFERED": "1"}


def table(out: Path):
    """The results table without the columns that differ between runs (timings, workers)."""
    import pandas as pd

    from handpinch.sweep.table import RUN_COLUMNS_PREFIXES

    df = pd.read_parquet(out / "results.parquet")
    return df[[c for c in df.columns if not c.startswith(RUN_COLUMNS_PREFIXES)]]


@pytest.fixture(scope="session")
def six_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweep") / "six.yaml"
    path.write_text(SIX, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def six_reference(six_file, tmp_path_factory) -> Path:
    """An uninterrupted run of the six-candidate sweep on the embedded cluster (two workers)."""
    from handpinch.cli import main

    out = tmp_path_factory.mktemp("reference")
    assert main(["sweep", str(six_file), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    return out


PYTHON = sys.executable
