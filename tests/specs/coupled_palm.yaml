# The little finger's spread follows the palm joint that also turns the thumb (in the URDF, by
# a <mimic>); the palm joint is on a branch of its own, so both are cross-branch couplings.
name: coupled_palm
hand_frame: base
couplings:
  little_spread: {follows: palm_fold, multiplier: -0.5, offset: 0.0}
digits:
  thumb: {joints: [thumb_cmc, thumb_mcp, thumb_ip], tip: thumb_tip}
  index: {joints: [index_spread, index_mcp, index_pip], tip: index_tip}
  middle: {joints: [middle_spread, middle_mcp, middle_pip], tip: middle_tip}
  ring: {joints: [ring_spread, ring_mcp, ring_pip], tip: ring_tip}
  little: {joints: [little_spread, little_mcp, little_pip], tip: little_tip}
