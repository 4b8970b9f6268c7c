"""docs/data/suite/records.schema.json describes the suite's records.json: the committed
records validate, a broken record does not, and the schema follows the code it describes."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

jsonschema = pytest.importorskip("jsonschema")

DATA = Path(__file__).resolve().parents[2] / "docs" / "data" / "suite"


@pytest.fixture(scope="module")
def schema():
    return json.loads((DATA / "records.schema.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def data():
    return json.loads((DATA / "records.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def validator(schema):
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _errors(validator, data) -> list[str]:
    return [f"{e.json_path}: {e.message}" for e in validator.iter_errors(data)]


def test_the_committed_records_validate(validator, data):
    assert not _errors(validator, data)


def test_the_schema_is_versioned_and_matches_the_code(schema):
    from decpomdp.suite.runner import CELL_FORMAT
    from decpomdp.suite.spec import KINDS

    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"].endswith(f":{schema['version']}")
    assert schema["properties"]["format"]["const"] == CELL_FORMAT
    record = schema["$defs"]["record"]
    assert record["properties"]["format"]["const"] == CELL_FORMAT
    assert set(record["properties"]["kind"]["enum"]) == set(KINDS)


def test_required_keys_are_the_keys_every_record_has(schema, data):
    common = set.intersection(*(set(r) for r in data["records"]))
    assert set(schema["$defs"]["record"]["required"]) == common


@pytest.mark.parametrize("key", ["status", "key", "problem", "value", "version"])
def test_a_record_missing_a_required_key_fails(validator, data, key):
    broken = copy.deepcopy(data)
    del broken["records"][0][key]
    assert any(f"'{key}' is a required property" in e for e in _errors(validator, broken))


def test_a_bad_status_fails(validator, data):
    broken = copy.deepcopy(data)
    broken["records"][0]["status"] = "done"
    assert _errors(validator, broken)


def test_a_skipped_record_needs_its_reason(validator, data):
    broken = copy.deepcopy(data)
    skipped = next(r for r in broken["records"] if r["status"] == "skipped")
    skipped["reason"] = None
    assert _errors(validator, broken)


def test_a_sampled_row_needs_its_error_bars(validator, data):
    broken = copy.deepcopy(data)
    sampled = next(r for r in broken["records"] if r["status"] == "ok" and r["sampled"])
    del sampled["ci95"]
    assert _errors(validator, broken)


def test_keys_added_later_are_allowed(validator, data):
    grown = copy.deepcopy(data)
    grown["records"][0]["a_key_added_later"] = {"any": "value"}
    grown["checks"][0]["another"] = 1
    grown["a_top_level_key"] = []
    assert not _errors(validator, grown)
