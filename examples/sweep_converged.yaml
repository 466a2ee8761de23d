# 24 candidates of the paper's Case 4 (4-DoF fingers, 5-DoF thumb) evaluated with the converged
# measure: the fraction of each digit's joint space from which a pinch can be formed with some
# partner configuration, from 1,024 Sobol samples per digit (16 replicates, so every ratio has a
# standard error), the partners' Res 1 grids seeding the search (docs/measures.md).
#
#   handpinch sweep examples/sweep_converged.yaml --out converged
#
# The three finger link ratios a3, a4, a5 (proximal, middle, distal phalanx, in hand lengths)
# vary around the paper's 0.23, 0.12, 0.10 on a 3 x 2 x 4 grid.

model: ../xacro/hand.xacro
args:
  finger_dof: 4
  thumb_dof: 5
parameters:
  finger_a3: {values: [0.20, 0.23, 0.26]}
  finger_a4: {values: [0.10, 0.14]}
  finger_a5: {values: [0.07, 0.09, 0.11, 0.13]}
design: grid
evaluate:
  pinches: [alignment, tip]
  measure: converged
  samples: 1024
  resolution: res1
  spec: paper_hand_length.yaml
objectives:
  alignment_fingers: {pinch: alignment, digit: fingers, goal: max}
  tip_thumb_half_hl: {pinch: tip, digit: thumb, span: 0.5, goal: max}
pareto: [alignment_fingers, tip_thumb_half_hl]
