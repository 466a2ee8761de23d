"""Where the test suite finds hand models: the paper's cases, fixtures and real hands.

Real hands by other people live in ``../shared/hands`` beside the repository; a user's clone
does not have it, so every test that reads one is marked ``needs_shared`` and skips without it.
The Allegro URDF of the ``example-robot-data`` wheel is always there.
"""

from __future__ import annotations

import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"
MODELS = TESTS / "models"
SPECS = TESTS / "specs"
HANDS = REPO.parent / "shared" / "hands"

needs_shared = pytest.mark.skipif(not HANDS.is_dir(), reason="../shared/hands is absent")

# name -> (model path under HANDS, spec or None, {digit: first independent joint})
SHARED = {
    "shadow": ("shadow_hand_dexurdf/shadow_hand_right.urdf", None,
               {"thumb": "THJ5", "index": "FFJ4", "middle": "MFJ4", "ring": "RFJ4", "little": "LFJ5"}),
    "inspire": ("inspire_hand_dexurdf/inspire_hand_right.urdf", None,
                {"thumb": "thumb_proximal_yaw_joint", "index": "index_proximal_joint",
                 "middle": "middle_proximal_joint", "ring": "ring_proximal_joint",
                 "little": "pinky_proximal_joint"}),
    "leap": ("leap_hand_dexurdf/leap_hand_right.urdf", None,
             {"thumb": "12", "index": "1", "middle": "5", "ring": "9"}),
    "ability_urdf": ("ability_hand_psyonic/URDF/ability_hand_right_large.urdf", None,
                     {"thumb": "thumb_q1", "index": "index_q1", "middle": "middle_q1",
                      "ring": "ring_q1", "little": "pinky_q1"}),
    "ability_mjcf": ("ability_hand_psyonic/mjcf/scene.xml", None,
                     {"thumb": "thumb_cmc", "index": "index_mcp", "middle": "middle_mcp",
                      "ring": "ring_mcp", "little": "pinky_mcp"}),
    "allegro_mjcf": ("allegro_hand_menagerie/right_hand.xml", None,
                     {"thumb": "thj0", "index": "ffj0", "middle": "mfj0", "ring": "rfj0"}),
    "aero_mjcf": ("aero_hand_open_menagerie/right_hand.xml", None,
                  {"thumb": "right_thumb_cmc_abd", "index": "right_index_mcp_flex",
                   "middle": "right_middle_mcp_flex", "ring": "right_ring_mcp_flex",
                   "little": "right_pinky_mcp_flex"}),
}

#: Every MJCF file among the shared hands.
SHARED_MJCF = tuple(name for name, (rel, _, _) in SHARED.items() if rel.endswith(".xml"))

#: Right/left pairs among the shared hands.
LEFT_RIGHT = {
    "shadow": ("shadow_hand_dexurdf/shadow_hand_right.urdf", "shadow_hand_dexurdf/shadow_hand_left.urdf"),
    "leap": ("leap_hand_dexurdf/leap_hand_right.urdf", "leap_hand_dexurdf/leap_hand_left.urdf"),
    "inspire": ("inspire_hand_dexurdf/inspire_hand_right.urdf", "inspire_hand_dexurdf/inspire_hand_left.urdf"),
}


def shared(rel: str) -> Path:
    """Path of a shared hand model; skips the calling test when ``../shared/hands`` is absent."""
    if not HANDS.is_dir():
        pytest.skip("../shared/hands is absent")
    return HANDS / rel


def erd_allegro() -> tuple[Path, Path] | None:
    """The Allegro URDF shipped in the example-robot-data wheel and its package folder."""
    rel = ("cmeel.prefix/share/example-robot-data/robots/allegro_hand_description/urdf/"
           "allegro_right_hand.urdf")
    for key in ("purelib", "platlib"):
        urdf = Path(sysconfig.get_paths()[key]) / rel
        if urdf.is_file():
            return urdf, urdf.parents[4]
    return None
