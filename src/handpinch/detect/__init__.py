"""Pinch detectors: pure functions on arrays of phalanx points (hand frame, hand lengths)."""
