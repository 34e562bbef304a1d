"""Field paths: parsing once into accessors, resolving on ROS-style objects and JSON dicts."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from servopneu.identify.logs.fieldpath import FieldPath, FieldPathError, list_fields


@pytest.mark.parametrize(
    "text, parts",
    [
        ("data", ("data",)),
        ("position[0]", ("position", 0)),
        ("header.stamp.sec", ("header", "stamp", "sec")),
        ("a[2][11].b_c", ("a", 2, 11, "b_c")),
    ],
)
def test_parse(text, parts):
    assert FieldPath.parse(text).parts == parts
    assert str(FieldPath.parse(text)) == text


@pytest.mark.parametrize(
    "text, where",
    [("", "is empty"), ("a.", "ends with '.'"), (".a", "character 1"), ("a[-1]", "character 2"),
     ("a[1", "character 2"), ("a b", "character 2"), ("1a", "character 1"), ("a[0]b", "character 5")],
)
def test_bad_syntax_says_where(text, where):
    with pytest.raises(FieldPathError) as info:
        FieldPath.parse(text)
    assert where in str(info.value)


def test_resolve_objects_and_dicts():
    msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=3, nanosec=4)), position=[0.5, 0.7])
    assert FieldPath.parse("position[1]").resolve(msg) == 0.7
    assert FieldPath.parse("header.stamp.sec").resolve(msg) == 3
    assert FieldPath.parse("a.b[0]").resolve({"a": {"b": [9.0]}}) == 9.0


@pytest.mark.parametrize(
    "text, message",
    [("position[2]", "position has 2 element(s)"), ("positon[0]", "positon does not exist"),
     ("header[0]", "header is not a sequence"), ("header.stamp.nsec", "header.stamp.nsec does not exist")],
)
def test_resolve_errors(text, message):
    msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=3, nanosec=4)), position=[0.5, 0.7])
    with pytest.raises(FieldPathError) as info:
        FieldPath.parse(text).resolve(msg)
    assert message in str(info.value)


def test_list_fields():
    msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=3, nanosec=4), frame_id="f"),
                          name=["piston"], position=[0.5], velocity=[])
    assert list_fields(msg) == ["header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "name[0]",
                                "position[0]", "velocity[]"]
    assert list_fields({"timestamp": {"sec": 1, "nsec": 2}, "y": 0.1}) == ["timestamp.sec", "timestamp.nsec", "y"]
