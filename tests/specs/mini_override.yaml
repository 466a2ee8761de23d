# Overrides on the mini hand: two fingers only, a tip given as an offset, a fixed hand length.
name: mini
hand_length: 0.2
digits:
  thumb: {joints: [j6, j7]}
  index:
    joints: [j0, j1]
    tip: {parent: l1, xyz: [0, 0, 0.025], name: index_pad}
  middle: {joints: [j2, j3], tip: l3}
ranges:
  j1: [0.0, 1.0]
