"""Golden payloads (schemas/examples/): current, and exactly what the Python codec reads back."""

from __future__ import annotations

import json

import pytest

from schemas.base import Message
from schemas.codec import decode, encoding_of, unpackb
from schemas.examples import example_messages, example_variants
from schemas.export import EXAMPLES_DIR, json_value
from schemas.pose import LAYOUTS, People2D


def test_golden_payloads_are_current() -> None:
    from cli.schema_cmd import stale_examples

    assert stale_examples() == [], "run `deixis schema` and commit schemas/examples"


EXAMPLES = [(type(m).schema_name, m) for m in example_messages()] + list(example_variants().items())


@pytest.mark.parametrize(("stem", "msg"), EXAMPLES, ids=[stem for stem, _ in EXAMPLES])
def test_golden_payload_decodes_to_its_example(stem: str, msg: Message) -> None:
    cls = type(msg)
    payload = (EXAMPLES_DIR / f"{stem}.msgpack").read_bytes()
    assert decode(payload, cls, encoding_of(cls)) == msg
    as_json = json.loads((EXAMPLES_DIR / f"{stem}.json").read_text("utf-8"))
    assert json_value(unpackb(payload)) == as_json


def test_blazepose_golden_payload_is_in_its_layout() -> None:
    payload = (EXAMPLES_DIR / "People2D.blazepose33.msgpack").read_bytes()
    msg = decode(payload, People2D, encoding_of(People2D))
    assert msg.layout == "blazepose33"
    assert "right_index" in msg.people[0].keypoints
    assert set(msg.people[0].keypoints) <= set(LAYOUTS["blazepose33"])
