"""Pinch detectors: pure functions on arrays of phalanx points (hand frame, model units).

Callers scale spans and distance tolerances given in hand lengths by ``hand.hand_length``
(``handpinch.evaluate`` does); the paper's hands have HL = 1.
"""
