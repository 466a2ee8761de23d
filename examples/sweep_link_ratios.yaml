# 100 candidates of the paper's Case 4 (4-DoF fingers, 5-DoF thumb): the three finger link
# ratios a3, a4, a5 (proximal, middle, distal phalanx, in hand lengths) varied around the
# paper's 0.23, 0.12, 0.10 on a 5 x 5 x 4 grid, each evaluated at Res 1 for alignment and tip
# pinch with the paper's measure and tolerances.
#
#   handpinch sweep examples/sweep_link_ratios.yaml --out link_ratios
#
# Writes link_ratios/results.parquet, link_ratios/report.html (+ PNGs) and one record per
# candidate in link_ratios/candidates/; run it again to resume after Ctrl-C.

model: ../xacro/hand.xacro
args:
  finger_dof: 4
  thumb_dof: 5
parameters:
  finger_a3: {values: [0.19, 0.21, 0.23, 0.25, 0.27]}
  finger_a4: {values: [0.10, 0.11, 0.12, 0.13, 0.14]}
  finger_a5: {values: [0.08, 0.09, 0.10, 0.11]}
design: grid
evaluate:
  pinches: [alignment, tip]
  measure: paper
  resolution: res1
  spec: paper_hand_length.yaml
objectives:
  alignment_fingers: {pinch: alignment, digit: fingers, goal: max}
  tip_thumb_half_hl: {pinch: tip, digit: thumb, span: 0.5, goal: max}
pareto: [alignment_fingers, tip_thumb_half_hl]
