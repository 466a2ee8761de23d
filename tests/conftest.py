"""Fixtures shared by the whole suite: the paper's hands, loaded once per session."""

from __future__ import annotations

import pytest

import handpinch
from handpinch.paper import CASES


@pytest.fixture(scope="session")
def paper_hands() -> dict[str, handpinch.Hand]:
    """``case1`` .. ``case4``, each loaded once for the session (a Hand is immutable)."""
    return {name: handpinch.load_hand(name) for name in CASES}


@pytest.fixture(scope="session")
def case1(paper_hands) -> handpinch.Hand:
    return paper_hands["case1"]


@pytest.fixture(scope="session")
def case4(paper_hands) -> handpinch.Hand:
    return paper_hands["case4"]
