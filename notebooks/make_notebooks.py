"""Write the three handpinch notebooks (without outputs) from the cells below.

Run ``python notebooks/make_notebooks.py`` after editing a cell; commit the ``.ipynb`` files.
Cells are kept here as plain text so that reviews see code, not JSON.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

# Shared first code cell: a headless-safe matplotlib backend and quieter warnings.
SETUP = """\
import warnings
import numpy as np
import matplotlib
import matplotlib.pyplot as plt
%matplotlib inline
warnings.filterwarnings("ignore", category=DeprecationWarning)
import handpinch
from handpinch.evaluate import evaluate
from handpinch.viz import HandViewer, hand_viewer
print("handpinch", handpinch.__version__)"""

QUICKSTART = [
    new_markdown_cell("""\
# Quick start: which pinches can the paper's four hands form?

handpinch reads a hand's kinematics (a URDF), samples every digit's joint grid, and detects the
configurations in which two digits can form a pinch (Kang et al. 2026):

* **alignment**: thumb and a finger with parallel, overlapping distal phalanges (pulp and
  three-jaw chuck pinch, Algorithm 1); **no_thumb**: the same with the index as reference;
* **lateral**: the thumb pad against the side of the index (Algorithm 2), per span;
* **tip**: fingertip to fingertip at a given span (Algorithm 3).

This notebook uses the paper's four kinematic structures (Table 2) at the coarsest grid, Res 1,
so that everything runs in a minute or so."""),
    new_code_cell(SETUP),
    new_markdown_cell("## The four cases\nFinger and thumb DoF, and how many configurations each digit's grid has at Res 1."),
    new_code_cell("""\
hands = {case: handpinch.load_hand(case) for case in ("case1", "case2", "case3", "case4")}
print(f"{'case':<6} " + " ".join(f"{d:>16}" for d in hands["case4"].digits))
for case, hand in hands.items():
    cells = []
    for name, digit in hand.digits.items():
        grid = handpinch.JointGrid.for_digit(digit, "res1")
        cells.append(f"{digit.dof} DoF {grid.size:>8,}")
    print(f"{case:<6} " + " ".join(f"{c:>16}" for c in cells))"""),
    new_markdown_cell("## Alignment and no-thumb pinch for every case\nThe detection ratio is detected / evaluated configurations of each digit."),
    new_code_cell("""\
evaluations = {case: evaluate(hand, resolution="res1", pinches=("alignment", "no_thumb"))
               for case, hand in hands.items()}
for pinch in ("alignment", "no_thumb"):
    print(pinch)
    for case, ev in evaluations.items():
        row = "  ".join(f"{d}={100 * r.ratio:6.2f}%" for d, r in ev.pinches[pinch].digits.items())
        print(f"  {case}: {row}   ({ev.timing_s[pinch]:.2f} s)")"""),
    new_code_cell("""\
fig, ax = plt.subplots(figsize=(7, 3))
digits = list(hands["case4"].digits)
width = 0.2
for k, (case, ev) in enumerate(evaluations.items()):
    ratios = [100 * ev.ratio("alignment", d) for d in digits]
    ax.bar(np.arange(len(digits)) + (k - 1.5) * width, ratios, width, label=case)
ax.set_xticks(range(len(digits)), digits)
ax.set_ylabel("detected (%)")
ax.set_title("Distal phalanx alignment, Res 1, eps = 1e-5")
ax.legend()
plt.show()"""),
    new_markdown_cell("## Lateral and tip pinch for Case 1\nThese scan spans of 0 to 1 (lateral) and 0 to 1.2 (tip) hand lengths."),
    new_code_cell("""\
case1 = evaluate(hands["case1"], resolution="res1", pinches=("alignment", "lateral", "tip"))
tip = case1.pinches["tip"]
fig, ax = plt.subplots(figsize=(7, 3))
for digit, result in tip.digits.items():
    ax.plot(tip.spans, result.by_span.sum(axis=1), marker="o", label=digit)
ax.set_xlabel("span (hand lengths)")
ax.set_ylabel("detected configurations")
ax.set_title("Tip pinch per span, Case 1, Res 1")
ax.legend()
plt.show()
print({d: f"{100 * r.ratio:.1f}%" for d, r in case1.pinches["lateral"].digits.items()}, "lateral")"""),
    new_markdown_cell("""\
## Look at it in 3D
The viewer draws the hand, the reachable fingertips of each digit (Fig. 6), the detected
fingertips of each pinch type per finger and span, and one example posture per pinch type.
Open **Open Controls** (top right) for a checkbox per cloud. The page is self-contained; clouds
are subsampled here to 1,500 points each so that the cell stays small."""),
    new_code_cell("""\
viewer = hand_viewer(hands["case1"], case1, max_points=1500)
print(len(viewer.layers), "clouds;", [e.name for e in viewer.examples])
viewer.notebook_html(height=480)"""),
    new_markdown_cell("""\
The same page from the command line: `handpinch evaluate case1 --out results/` then
`handpinch view case1 --results results/results.npz --static case1.html` (or without `--static`
to serve it live on 127.0.0.1)."""),
]

OWN_HAND = [
    new_markdown_cell("""\
# Your own hand: the Allegro hand

Any URDF, xacro or MJCF file works. handpinch detects which joint chain is which digit and where the hand frame is;
a `HandSpec` overrides any of it. Here: the Allegro right hand shipped by the
`example-robot-data` package."""),
    new_code_cell(SETUP),
    new_code_cell("""\
import importlib.metadata
share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
urdf = share / "example-robot-data" / "robots" / "allegro_hand_description" / "urdf" / "allegro_right_hand.urdf"
print(urdf, urdf.exists())"""),
    new_markdown_cell("## Detection\n`package_dirs` names the folder that holds the `package://` meshes, for the viewer."),
    new_code_cell("""\
hand = handpinch.load_hand(urdf, package_dirs=[str(share)])
print(f"{hand.name}: hand length {hand.hand_length:.3f} m, {hand.handedness} hand")
for name, digit in hand.digits.items():
    ranges = ", ".join(f"{j} [{lo:+.2f}, {hi:+.2f}]" for j, lo, hi in zip(digit.joints, digit.lower, digit.upper))
    print(f"  {name:<7} tip {digit.tip:<14} {ranges}")
print("hand frame in the model's world frame:")
print(np.round(hand.world_from_hand, 3))"""),
    new_markdown_cell("""\
## The spec
What was detected, fully resolved, as a spec you can save, edit and load again with
`handpinch.load_hand(urdf, "allegro.yaml")` (the command line: `handpinch info HAND --write-spec FILE`).
The format is in `docs/hand-spec.md`."""),
    new_code_cell("""\
from handpinch.spec import write_spec
write_spec(hand.spec, "allegro.yaml")
print(open("allegro.yaml", encoding="utf-8").read()[:900])"""),
    new_markdown_cell("## Results at Res 1\nThe Allegro hand has no little finger; its spans are in hand lengths (HL above)."),
    new_code_cell("""\
ev = evaluate(hand, resolution="res1")
for pinch, result in ev.pinches.items():
    if result.not_applicable:
        print(f"{pinch:<10} not applicable: {result.not_applicable}")
        continue
    row = "  ".join(f"{d}={100 * r.ratio:6.2f}%" for d, r in result.digits.items())
    print(f"{pinch:<10} {row}   ({ev.timing_s[pinch]:.1f} s)")"""),
    new_code_cell("""\
fig = plt.figure(figsize=(6, 5))
ax = fig.add_subplot(projection="3d")
from handpinch.kinematics import sample_digit
for name in hand.digits:
    tips = sample_digit(hand, name, ev.pinches["alignment"].digits[name].grid).tip
    mask = ev.pinches["tip"].digits[name].mask if name in ev.pinches["tip"].digits else None
    ax.scatter(*tips[::3].T, s=1, alpha=0.15)
    if mask is not None and name != "thumb":
        ax.scatter(*tips[mask][::3].T, s=2, label=f"{name} tip pinch")
ax.set_xlabel("x_o"); ax.set_ylabel("y_o"); ax.set_zlabel("z_o")
ax.legend(loc="upper left", fontsize=7)
ax.set_title("Allegro: reachable fingertips and tip-pinch detections (hand frame)")
plt.show()"""),
    new_code_cell("""\
# Meshes are embedded once per hand drawn: pose the one hand at a tip pinch instead of adding copies.
viewer = hand_viewer(hand, ev, max_points=1000, examples=None)
example = viewer.add_example(("tip", "index"), ev, copy=False)
print(example.name, "thumb", example.reference_index, "index", example.partner_index)
viewer.notebook_html(height=480)"""),
]

COMPARE = [
    new_markdown_cell("""\
# Comparing designs: a sweep over the fingers' link ratios

`xacro/hand.xacro` builds the paper's hands from arguments: DoF, link lengths (in hand lengths)
and joint ranges. A **sweep file** says which arguments vary and what ranks the candidates;
`handpinch.sweep.sweep` evaluates every candidate on a local Dask cluster (one process per
core), keeps each record as it arrives, and writes a results table and a report with the
Pareto front of two objectives (`docs/sweeps.md`). Here the proximal and middle phalanges of the
fingers (`finger_a3`, `finger_a4`) vary for the Case 1 structure (3-DoF fingers, 4-DoF thumb):
six candidates at Res 1 with the paper's measure."""),
    new_code_cell(SETUP),
    new_code_cell("""\
import tempfile
from pathlib import Path
from handpinch.paper import data_dir
from handpinch.sweep import sweep

workdir = Path(tempfile.mkdtemp(prefix="handpinch-designs-"))
# The paper's normalised hand length on every candidate, so spans mean the same on each.
(workdir / "hand_length.yaml").write_text("hand_length: 1.0\\n", encoding="utf-8")
(workdir / "link_ratios.yaml").write_text(f\"\"\"
model: {data_dir("xacro") / "hand.xacro"}
args: {{finger_dof: 3, thumb_dof: 4}}
parameters:
  finger_a3: {{values: [0.18, 0.23, 0.28]}}
  finger_a4: {{values: [0.18, 0.22]}}
design: grid
evaluate:
  pinches: [alignment, tip]
  measure: paper
  resolution: res1
  spec: hand_length.yaml
objectives:
  alignment_fingers: {{pinch: alignment, digit: fingers, goal: max}}
  tip_thumb_half_hl: {{pinch: tip, digit: thumb, span: 0.5, goal: max}}
pareto: [alignment_fingers, tip_thumb_half_hl]
\"\"\", encoding="utf-8")
out = workdir / "link_ratios"
outcome = sweep(workdir / "link_ratios.yaml", out, workers=2)
print(f"{outcome.total} candidates: {outcome.computed} computed, {outcome.failed} failed, "
      f"{outcome.seconds:.1f} s")"""),
    new_markdown_cell("One row per candidate in `results.parquet`; the objectives are computed from the records:"),
    new_code_cell("""\
import pandas as pd

df = pd.read_parquet(out / "results.parquet")
cols = ["index", "key", "finger_a3", "finger_a4", "objective.alignment_fingers",
        "objective.tip_thumb_half_hl", "seconds"]
df[cols].sort_values("objective.alignment_fingers", ascending=False)"""),
    new_markdown_cell("""\
The report's Pareto front (`report.html` shows it with each parameter against each objective):
no candidate on the red line is beaten in both objectives by another."""),
    new_code_cell("""\
from IPython.display import Image

Image(filename=str(out / "pareto.png"), width=560)"""),
    new_markdown_cell("""\
The best candidate by the first objective, its hand rebuilt from its record (as
`handpinch view --sweep DIR --key KEY` does), with its alignment detections in 3D. Records hold
ratios, not masks, so the detections are evaluated again here:"""),
    new_code_cell("""\
from handpinch.sweep.candidate import ranking, rebuild

goals, ranked = ranking(out)
best = ranked[0]
print("best by", goals[0].name, ":", best.label(("finger_a3", "finger_a4")))
hand = rebuild(best, workdir / "best")
viewer = hand_viewer(hand, evaluate(hand, resolution="res1", pinches=("alignment",)), max_points=1000)
viewer.notebook_html(height=420)"""),
]

NOTEBOOKS = {
    "01_quickstart.ipynb": QUICKSTART,
    "02_your_own_hand.ipynb": OWN_HAND,
    "03_compare_designs.ipynb": COMPARE,
}


def write_all() -> list[Path]:
    """Write every notebook next to this script, without outputs."""
    written = []
    for name, cells in NOTEBOOKS.items():
        nb = new_notebook(cells=cells, metadata={
            "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"},
            "language_info": {"name": "python"},
        })
        for k, cell in enumerate(nb.cells):  # stable ids keep regenerated files diff-free
            cell.id = f"{name.split('_')[0]}-{k:02d}"
        path = HERE / name
        nbformat.write(nb, path)
        written.append(path)
    return written


if __name__ == "__main__":
    for p in write_all():
        print(p)
