# The thumb's rotation follows the palm joint that also spreads the little finger (in the URDF,
# by a <mimic>); the palm joint is on a branch of its own, so both are cross-branch couplings.
name: coupled_palm
hand_frame: base
couplings:
  thumb_cmc: {follows: palm_fold, multiplier: 1.0, offset: 0.1}
digits:
  thumb: {joints: [thumb_cmc, thumb_mcp, thumb_ip], tip: thumb_tip}
  index: {joints: [index_spread, index_mcp, index_pip], tip: index_tip}
  middle: {joints: [middle_spread, middle_mcp, middle_pip], tip: middle_tip}
  ring: {joints: [ring_spread, ring_mcp, ring_pip], tip: ring_tip}
  little: {joints: [little_spread, little_mcp, little_pip], tip: little_tip}
