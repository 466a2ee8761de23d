# Names a joint the mini hand does not have.
digits:
  thumb: {joints: [j6, j7]}
  index: {joints: [j0, no_such_joint]}
