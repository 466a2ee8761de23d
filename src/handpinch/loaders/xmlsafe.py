"""Parsing untrusted XML: size limits, no DTDs or entities, numbers that name their joint.

A model may come from anyone, so XML with DOCTYPE/ENTITY declarations (entity expansion,
external entities) is refused before any parser sees it, and files larger than any hand model
are refused before they are read.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import ModelError

# Larger model files than this are refused before parsing: hand models are a few MB at most.
MAX_BYTES = 64 * 2**20
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def parse_xml_text(data: bytes, where: str) -> ET.Element:
    """Parse XML bytes, refusing DTDs and entities (billion laughs, external entities)."""
    if not data.strip():
        raise ModelError(where, "empty file")
    if b"\x00" in data[:4096]:
        raise ModelError(where, "not an XML text file (binary content)")
    if _DECLARATION.search(data):
        raise ModelError(where, "XML DOCTYPE/ENTITY declarations are refused (entity expansion is unsafe)")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise ModelError(where, f"malformed XML: {exc}") from None


def read_xml(path: Path) -> ET.Element:
    """Read and parse an XML file safely; ModelError names the file on any problem."""
    if not path.exists():
        raise ModelError(path, "no such file")
    if path.is_dir():
        raise ModelError(path, "is a folder, not a model file")
    if path.stat().st_size > MAX_BYTES:
        raise ModelError(path, f"larger than {MAX_BYTES // 2**20} MB; refused")
    return parse_xml_text(path.read_bytes(), str(path))


def number(text: str | None, default: float, where: str, what: str, *, joint: str | None = None) -> float:
    """An attribute value as a float; ``default`` when absent, ModelError naming ``what`` if not a number."""
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ModelError(where, f"{what}: '{text}' is not a number", joint=joint) from None


def numbers(text: str | None, n: int, where: str, what: str, default: float = 0.0) -> list[float]:
    """The first ``n`` numbers of a space-separated attribute, padded with ``default``."""
    values = [number(v, default, where, what) for v in (text or "").split()]
    return (values + [default] * n)[:n]


def check_range(where: str, joint: str, lo: float, hi: float) -> None:
    """Refuse a joint limit that is not finite or is inverted, naming the joint."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ModelError(where, f"joint '{joint}' has a non-finite limit [{lo}, {hi}]", joint=joint)
    if lo > hi:
        raise ModelError(where, f"joint '{joint}' has an inverted limit [{lo}, {hi}]", joint=joint)
