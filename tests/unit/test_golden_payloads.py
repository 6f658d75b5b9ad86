"""Golden payloads (schemas/examples/): current, and exactly what the Python codec reads back."""

from __future__ import annotations

import json

import pytest

from schemas.base import Message
from schemas.codec import decode, encoding_of, unpackb
from schemas.examples import example_messages
from schemas.export import EXAMPLES_DIR, json_value


def test_golden_payloads_are_current() -> None:
    from cli.schema_cmd import stale_examples

    assert stale_examples() == [], "run `deixis schema` and commit schemas/examples"


@pytest.mark.parametrize("msg", example_messages(), ids=lambda m: type(m).schema_name)
def test_golden_payload_decodes_to_its_example(msg: Message) -> None:
    cls = type(msg)
    payload = (EXAMPLES_DIR / f"{cls.schema_name}.msgpack").read_bytes()
    assert decode(payload, cls, encoding_of(cls)) == msg
    as_json = json.loads((EXAMPLES_DIR / f"{cls.schema_name}.json").read_text("utf-8"))
    assert json_value(unpackb(payload)) == as_json
