# The Ability hand's MJCF drives each finger's PIP joint from its MCP joint with an actuator
# rather than an equality constraint, so the model itself does not say they are coupled. The
# URDF of the same hand does (mimic, multiplier 1.05851325); in the MJCF the PIP zero lies
# 0.766 rad before the URDF's, hence the offset.
couplings:
  index_pip: {follows: index_mcp, multiplier: 1.05851325, offset: 0.766}
  middle_pip: {follows: middle_mcp, multiplier: 1.05851325, offset: 0.766}
  ring_pip: {follows: ring_mcp, multiplier: 1.05851325, offset: 0.766}
  pinky_pip: {follows: pinky_mcp, multiplier: 1.05851325, offset: 0.766}
