"""Reading YAML into validated objects: messages name the file, the key path and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import Field, model_validator

from emato_sumo.core.config import KeyedValueError, StrictModel, key_path, parse, read_yaml
from emato_sumo.errors import InputError


class Inner(StrictModel):
    rate: float = Field(gt=0)


class Outer(StrictModel):
    inner: Inner
    items: tuple[Inner, ...] = ()
    low: float = 0.0
    high: float = 1.0

    @model_validator(mode="after")
    def _ordered(self) -> "Outer":
        if not self.low < self.high:
            raise KeyedValueError("high", "must be above low")
        return self


def test_key_paths_join_names_and_indices() -> None:
    assert key_path(("traffic", "lanes", 0, "lane")) == "traffic.lanes[0].lane"
    assert key_path(()) == ""


@pytest.mark.parametrize(("data", "key", "fragment"), [
    ({"inner": {"rate": -1}}, "inner.rate", "must be a finite number > 0 (got -1)"),
    ({"inner": {"rate": 1, "extra": 2}}, "inner.extra", "unknown key"),
    ({}, "inner", "required key is missing"),
    ({"inner": {"rate": 1}, "items": [{"rate": 1}, {"rate": 0}]}, "items[1].rate", "must be a finite number > 0 (got 0)"),
    ({"inner": {"rate": 1}, "low": 2.0, "high": 1.0}, "high", "must be above low"),
])
def test_validation_errors_name_the_key(data: dict, key: str, fragment: str) -> None:
    with pytest.raises(InputError) as caught:
        parse(Outer, data, source="file.yaml")
    error = caught.value
    assert error.key == key and error.source == "file.yaml" and fragment in str(error)
    assert str(error).startswith(f"file.yaml: {key}: ")


def test_several_errors_are_listed_one_per_line() -> None:
    with pytest.raises(InputError) as caught:
        parse(Outer, {"inner": {"rate": 0}, "low": "x"}, source="f.yaml")
    text = str(caught.value)
    assert "\n  inner.rate:" in text and "\n  low:" in text and caught.value.key is None


def test_read_yaml_refuses_what_is_not_a_mapping(tmp_path: Path) -> None:
    (tmp_path / "list.yaml").write_text("- a\n- b\n")
    (tmp_path / "broken.yaml").write_text("a: [1,\n")
    with pytest.raises(InputError, match="mapping"):
        read_yaml(tmp_path / "list.yaml")
    with pytest.raises(InputError, match="not valid YAML"):
        read_yaml(tmp_path / "broken.yaml")
    with pytest.raises(InputError, match="file not found"):
        read_yaml(tmp_path / "none.yaml")
    (tmp_path / "ok.yaml").write_text("a: 1\nb: {c: [1, 2]}\n")
    assert read_yaml(tmp_path / "ok.yaml") == {"a": 1, "b": {"c": [1, 2]}}
