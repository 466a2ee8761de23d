"""Loading a hand: model file -> Pinocchio model -> completed spec -> Hand."""

from __future__ import annotations

from .hand import build_hand, load_hand

__all__ = ["build_hand", "load_hand"]
