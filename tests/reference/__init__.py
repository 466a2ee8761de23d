"""The paper's evaluation loops written plainly: the slow, obviously-correct twins of the
fast detectors in ``handpinch.detect``. Tests and benchmarks compare the two mask for mask."""
