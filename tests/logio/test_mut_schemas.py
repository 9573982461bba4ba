"""The vsctl-log/1 channel schemas (:mod:`vsctl.logio.schemas`) against the format's channel table
written out again here (docs/log-format.md: each channel's schema name, fields, JSON types and
units), the schema text as JSON Schema reads it (the standard library's ``json``), and what the
reader requires of each field (``field_kinds``) with the text it names when a value is wrong.
Written for the survivors of a mutation run (docs/testing.md)."""

from __future__ import annotations

import json

import pytest

from vsctl.logio import schemas as S
from vsctl.logio.schemas import FieldKind, field_kinds, schema_bytes

# (JSON type, items' type or None, unit or "") of every field, in the format's order
N2, I2 = ("array", "number", 2), ("array", "integer", 2)
SPEC: dict[str, tuple[str, dict[str, tuple[object, ...]]]] = {
    "/rig/encoder": ("vsctl.EncoderSample", {
        "tick": ("integer", ""), "t": ("number", "s"), "counts": (*I2, "counts"),
        "q": (*N2, "rad"), "qd": (*N2, "rad/s")}),
    "/rig/torque": ("vsctl.TorqueSample", {
        "tick": ("integer", ""), "t": ("number", "s"), "tau": (*N2, "N·m"),
        "tau_demand": (*N2, "N·m"), "dac": (*I2, "code")}),
    "/rig/camera": ("vsctl.PixelSample", {
        "frame": ("integer", ""), "t": ("number", "s"), "tick": ("integer", ""),
        "xs": (*N2, "px"), "valid": ("boolean", "")}),
    "/controller/state": ("vsctl.ControllerState", {
        "tick": ("integer", ""), "t": ("number", "s"), "mode": ("string", ""),
        "xsd": (*N2, "px"), "xsd_dot": (*N2, "px/s"), "xs_hat": ("array", "number?", 2, "px"),
        "xs_dot_hat": (*N2, "px/s"), "s_sdelta": (*N2, "px/s"), "sq_hat": (*N2, "rad/s"),
        "xr_dot": (*N2, "px/s"), "theta_hat": ("array", "number", None, "SI")}),
    "/rig/events": ("vsctl.Event", {
        "t": ("number", "s"), "level": ("string", ""), "code": ("string", ""),
        "text": ("string", ""), "data": ("object?", "")}),
    "/sim/truth": ("vsctl.SimTruth", {
        "tick": ("integer", ""), "t": ("number", "s"), "q": (*N2, "rad"), "qd": (*N2, "rad/s"),
        "z": (*N2, "rad"), "xs": (*N2, "px")}),
}


def test_the_topics_and_metadata_names_are_the_formats():
    assert (S.FORMAT, S.TRIAL_METADATA, S.TRUTH_METADATA) == (
        "vsctl-log/1", "vsctl.trial", "vsctl.truth")
    topics = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE, S.TOPIC_EVENTS,
              S.TOPIC_TRUTH)
    assert topics == tuple(SPEC)
    assert list(S.SCHEMAS) == list(SPEC)


@pytest.mark.parametrize("topic", list(SPEC))
def test_each_schema_text_is_the_formats_channel(topic):
    name, fields = SPEC[topic]
    doc = json.loads(schema_bytes(topic))
    assert S.SCHEMAS[topic][0] == name
    assert doc["title"] == name
    assert doc["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert doc["type"] == "object"
    assert isinstance(doc["description"], str) and doc["description"]
    assert list(doc["properties"]) == list(fields)
    assert doc["required"] == list(fields)
    for key, (kind, *rest) in fields.items():
        prop = doc["properties"][key]
        unit = rest[-1]
        # the event's level is the one field without a description: the test below
        desc = prop.get("description", "") if key == "level" else prop["description"]
        assert desc or key == "level", key
        assert not desc.startswith("["), key
        if unit:
            assert desc.endswith(f" [{unit}]"), (key, desc)
        else:
            assert not desc.endswith("]"), (key, desc)
        if kind == "array":
            items, length = rest[0], rest[1]
            want = ["number", "null"] if items == "number?" else items
            assert prop["items"] == {"type": want}, key
            if length is None:
                assert "minItems" not in prop and "maxItems" not in prop
            else:
                assert (prop["minItems"], prop["maxItems"]) == (length, length), key
        elif kind == "object?":
            assert prop["type"] == ["object", "null"]
        else:
            assert prop["type"] == kind, key
    if topic == S.TOPIC_EVENTS:
        assert doc["properties"]["level"]["enum"] == ["info", "warning", "error"]


@pytest.mark.xfail(strict=True, reason="the format requires a description of every field; the "
                   "event's level has none, and adding one changes the bytes of every log "
                   "(pinned by the recorder's and the replay's byte tests)")
def test_the_events_level_has_a_description():
    assert "description" in json.loads(schema_bytes(S.TOPIC_EVENTS))["properties"]["level"]


def test_the_schema_text_is_indented_json():
    text = schema_bytes(S.TOPIC_CAMERA).decode()
    assert text.startswith('{\n  "$schema": ')
    assert json.loads(text) == S.SCHEMAS[S.TOPIC_CAMERA][1]


@pytest.mark.parametrize("topic", list(SPEC))
def test_the_fields_the_reader_requires_are_the_formats(topic):
    kinds = field_kinds(topic)
    assert kinds is not None
    want = {}
    for key, (kind, *rest) in SPEC[topic][1].items():
        if kind == "array":
            items, length = rest[0], rest[1]
            want[key] = FieldKind("array", str(items).rstrip("?"), length, items == "number?")
        elif kind == "object?":
            want[key] = FieldKind("object")
        elif key == "level":
            want[key] = FieldKind("string", choices=("info", "warning", "error"))
        else:
            want[key] = FieldKind(str(kind))
    assert kinds == want


def test_a_channel_the_format_does_not_define_has_no_required_fields():
    assert field_kinds("/other") is None
    assert field_kinds("/rig") is None


@pytest.mark.parametrize(("kind", "text"), [
    (FieldKind("number"), "a finite number"),
    (FieldKind("integer"), "an integer"),
    (FieldKind("boolean"), "true or false"),
    (FieldKind("string"), "a string"),
    (FieldKind("object"), "an object or null"),
    (FieldKind("string", choices=("info", "warning", "error")), "one of info, warning, error"),
    (FieldKind("array", "number", 2), "a list of 2 numbers"),
    (FieldKind("array", "integer", 2), "a list of 2 integers"),
    (FieldKind("array", "number", 2, nullable=True), "a list of 2 numbers or nulls"),
    (FieldKind("array", "number", None), "a list of numbers"),
    (FieldKind("array", "boolean", 3), "a list of 3 boolean"),
])
def test_what_a_wrong_value_is_told_it_should_be(kind, text):
    assert kind.expected() == text


def test_a_field_kind_is_frozen():
    kind = FieldKind("number")
    with pytest.raises(AttributeError):
        kind.kind = "integer"  # type: ignore[misc]


def test_a_schema_without_item_types_or_of_unequal_bounds_reads_as_the_format_says(monkeypatch):
    # an array property without items is of numbers; a length only when both bounds agree
    props = {"a": {"type": "array"}, "b": {"type": "array", "items": {"type": "integer"},
                                           "minItems": 1, "maxItems": 3},
             "c": {"type": "array", "items": {"type": ["null", "integer"]}, "maxItems": 2},
             "d": {"type": "number"}, "e": {"type": "array", "items": {"type": ["integer"]}}}
    monkeypatch.setitem(S.SCHEMAS, "/made", ("x", {"properties": props, "required": list(props)}))
    assert field_kinds("/made") == {
        "a": FieldKind("array", "number", None), "b": FieldKind("array", "integer", None),
        "c": FieldKind("array", "integer", None, nullable=True), "d": FieldKind("number"),
        "e": FieldKind("array", "integer", None)}  # a list of types without null: not nullable
