# Hand spec for sweeps over xacro/hand.xacro: hold the hand length at the paper's normalised
# 1.0 HL, so the spans and distance tolerances (in hand lengths) mean the same on every
# candidate. Without it the hand length is estimated from each model and varies with its links.
hand_length: 1.0
