"""Safe XML parsing: refusals name the file, numbers name the joint."""

from __future__ import annotations

import pytest

from handpinch.errors import ModelError
from handpinch.loaders import xmlsafe
from handpinch.loaders.xmlsafe import check_range, number, numbers, parse_xml_text, read_xml
from hands_catalog import MODELS


@pytest.mark.parametrize(("name", "match"), [
    ("truncated.urdf", "malformed XML"),
    ("laughs.urdf", "DOCTYPE/ENTITY"),
    ("external_entity.urdf", "DOCTYPE/ENTITY"),
    ("empty.urdf", "empty file"),
    ("binary.urdf", "binary content"),
])
def test_unsafe_or_broken_files_are_refused(name, match):
    path = MODELS / name
    with pytest.raises(ModelError, match=match) as info:
        read_xml(path)
    assert info.value.path == str(path) and str(info.value).startswith(f"{path}: ")


def test_declarations_are_refused_in_any_case_and_spacing():
    for text in (b"<!doctype r><r/>", b"<!  ENTITY x 'y'><r/>", b'<?xml version="1.0"?><!DOCTYPE r [ ]><r/>'):
        with pytest.raises(ModelError, match="DOCTYPE/ENTITY"):
            parse_xml_text(text, "inline")
    assert parse_xml_text(b"<robot name='x'><!-- a DOCTYPE word in a comment --></robot>", "ok").tag == "robot"


def test_size_limit_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "big.urdf"
    path.write_text("<robot name='x'>" + " " * 2000 + "</robot>")
    monkeypatch.setattr(xmlsafe, "MAX_BYTES", 1000)
    with pytest.raises(ModelError, match="refused") as info:
        read_xml(path)
    assert info.value.path == str(path)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(ModelError, match="no such file"):
        read_xml(tmp_path / "none.urdf")
    with pytest.raises(ModelError, match="is a folder"):
        read_xml(tmp_path)


def test_numbers_name_what_and_joint():
    assert number(None, 2.5, "f", "x") == 2.5 and number("1e-3", 0.0, "f", "x") == 1e-3
    assert numbers("1 2", 4, "f", "size", default=7.0) == [1.0, 2.0, 7.0, 7.0]
    with pytest.raises(ModelError, match="joint 'j1' lower limit: 'abc' is not a number") as info:
        number("abc", 0.0, "hand.urdf", "joint 'j1' lower limit", joint="j1")
    assert (info.value.path, info.value.joint) == ("hand.urdf", "j1")


def test_check_range_names_the_joint():
    check_range("f", "j", -1.0, 1.0)
    with pytest.raises(ModelError, match="non-finite") as info:
        check_range("f", "j2", float("nan"), 1.0)
    assert info.value.joint == "j2"
    with pytest.raises(ModelError, match="inverted") as info:
        check_range("f", "j3", 1.0, 0.0)
    assert info.value.joint == "j3"
