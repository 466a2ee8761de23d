# A tip offset from a link the mini hand does not have.
digits:
  thumb: {joints: [j6, j7]}
  index: {joints: [j0, j1], tip: {parent: fingernail, xyz: [0, 0, 0.01]}}
