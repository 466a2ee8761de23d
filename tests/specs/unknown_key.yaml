digits:
  thumb: {joints: [j6, j7], tipp: l7}
