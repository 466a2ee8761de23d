"""Coarse grids and loose tolerances shared by the viewer's tests, so that the brute-force twins
of the detectors run in a second and still detect something to look at."""

from __future__ import annotations

import shutil

import numpy as np

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
STEP_DEG = 30.0
EPS = {"alignment": 2e-3, "tip": 0.02, "lateral": 0.02}
TIP_SPANS = np.array([0.2, 0.4, 0.6])
LATERAL_SPANS = np.array([0.1, 0.2])
LATERAL_SAMPLES = 5
