"""A stage's own sections (``plan``'s :class:`PlanSettings`) load as the whole :class:`Config` would give them."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from ballbotnav.errors import ConfigError
from ballbotnav.stages import plan as plan_stage
from ballbotnav.stages.sections import load_sections, sections_yaml
from ballbotnav.stages.settings import Config, load_config


def test_plan_settings_are_sections_of_config_with_their_types_and_defaults() -> None:
    whole = {field.name: field for field in dataclasses.fields(Config)}
    hints, whole_hints = (
        typing.get_type_hints(plan_stage.PlanSettings),
        typing.get_type_hints(Config),
    )
    for field in dataclasses.fields(plan_stage.PlanSettings):
        assert field.name in whole
        assert hints[field.name] is whole_hints[field.name]
        assert getattr(plan_stage.PlanSettings(), field.name) == getattr(
            Config(), field.name
        )
        assert field.metadata == whole[field.name].metadata


def test_plan_reads_and_records_only_its_sections() -> None:
    names = {field.name for field in dataclasses.fields(plan_stage.PlanSettings)}
    assert set(plan_stage.SECTIONS) <= names


def test_without_a_file_the_sections_are_the_defaults() -> None:
    assert load_sections(plan_stage.PlanSettings, None) == plan_stage.PlanSettings()


def test_a_file_gives_the_sections_load_config_gives(tmp_path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(
        "plan: {criterion: distance, goal: [1, 2]}\nsupervisor: {goal_wait_s: 3}\nverification: {workers: 1}\n"
    )
    sections = load_sections(plan_stage.PlanSettings, path)
    whole = load_config(path)
    for field in dataclasses.fields(sections):
        assert getattr(sections, field.name) == getattr(whole, field.name)
    assert (
        sections.plan.criterion == "distance" and sections.supervisor.goal_wait_s == 3.0
    )
    assert sections_yaml(sections, *plan_stage.SECTIONS) == sections_yaml(
        whole, *plan_stage.SECTIONS
    )


@pytest.mark.parametrize(
    "text",
    [
        "verification: {workers: -1}\n",  # a section plan does not read is still checked
        "nosuchsection: {}\n",
        "plan: {criterion: fast}\n",
        "primitives: [1, 2]\n",
    ],
)
def test_a_bad_file_is_refused_with_the_message_of_load_config(
    tmp_path, text: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as whole:
        load_config(path)
    with pytest.raises(ConfigError) as sections:
        load_sections(plan_stage.PlanSettings, path)
    assert str(sections.value) == str(whole.value)


def test_a_missing_file_is_refused_with_the_message_of_load_config(tmp_path) -> None:
    with pytest.raises(ConfigError) as whole:
        load_config(tmp_path / "none.yaml")
    with pytest.raises(ConfigError) as sections:
        load_sections(plan_stage.PlanSettings, tmp_path / "none.yaml")
    assert str(sections.value) == str(whole.value)
