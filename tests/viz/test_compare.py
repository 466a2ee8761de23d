"""Hands side by side: each under its own path, placed apart, with its own ratios."""

from __future__ import annotations

import numpy as np
import pytest

from handpinch.errors import OptionError
from handpinch.viz import compare_viewer
from handpinch.viz.compare import scene_labels
from handpinch.viz.recorder import decode_commands


def test_two_hands_side_by_side_with_their_ratios(hand, evaluation, paper_hands):
    other = paper_hands["case1"]
    cmp = compare_viewer([other, hand], [None, evaluation], max_points=200)
    paths = cmp.paths()
    assert cmp.labels == ["case1", "case4"]
    for label in cmp.labels:
        assert any(p.startswith(f"/handpinch/{label}/hand/visuals/") for p in paths)
        assert f"/handpinch/{label}/reachable/thumb" in paths
    assert any(p.startswith("/handpinch/case4/detections/tip/") for p in paths)
    assert not any(p.startswith("/handpinch/case1/detections/") for p in paths)
    page = cmp.static_html()
    roots = {c["path"]: np.array(c["matrix"]).reshape(4, 4, order="F") for c in decode_commands(page)
             if c["type"] == "set_transform" and c["path"] in ("/handpinch/case1", "/handpinch/case4")}
    gap = np.linalg.norm(roots["/handpinch/case1"][:3, 3] - roots["/handpinch/case4"][:3, 3])
    assert gap > 0.5 * max(hand.hand_length, other.hand_length)  # not drawn on top of each other
    table = cmp.ratio_table_html()
    ratio = evaluation.pinches["tip"].digits["middle"].ratio
    assert f"{100 * ratio:.2f} %" in table and "case1" in table and "case4" in table
    assert "data-paths" in page and 'summary>case4: legend' in page


def test_labels_are_path_safe_and_unique():
    assert scene_labels(["case4", "case4", "my hand/v2", "<x>"]) == ["case4", "case4_2", "my_hand_v2", "x"]


def test_one_result_per_hand(hand, evaluation):
    with pytest.raises(OptionError, match="one result per hand"):
        compare_viewer([hand, hand], [evaluation])
