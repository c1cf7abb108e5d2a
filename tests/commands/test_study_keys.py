"""Dotted scenario keys and the study's design grid and seeds (no simulation)."""

import os
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pytest

from triadcal.dataclass_keys import (
    ScenarioKeyError,
    get_key,
    leaf_keys,
    parse_value,
    seed_keys,
    split_values,
    with_key,
)
from triadcal.diagrams.scenario import Scenario
from triadcal.study import StudyFolderError, prepare_study_folder
from triadcal.study_spec import StudySpec, StudySpecError, load_study_file, plan_trials


@dataclass
class Inner:
    rate_hz: float = 500.0
    bits: int = 16
    kind: Literal["a", "b"] = "a"
    instance_seed: int = 0


@dataclass
class Channel:
    name: str = "c"
    cutoff_hz: float = 250.0


@dataclass
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    channels: list[Channel] = field(default_factory=lambda: [Channel("a"), Channel("b")])
    joints: list[int] = field(default_factory=list)
    limit: float | None = None
    flag: bool = False
    seed: int = 0


def test_leaf_keys_get_and_with_key():
    o = Outer()
    assert leaf_keys(o) == [
        "name",
        "inner.rate_hz",
        "inner.bits",
        "inner.kind",
        "inner.instance_seed",
        "channels[0].name",
        "channels[0].cutoff_hz",
        "channels[1].name",
        "channels[1].cutoff_hz",
        "joints",
        "limit",
        "flag",
        "seed",
    ]
    changed = with_key(o, "inner.rate_hz", 2000.0)
    assert changed.inner.rate_hz == 2000.0 and get_key(changed, "inner.bits") == 16
    assert o.inner.rate_hz == 500.0  # the original is untouched
    assert seed_keys(o) == ["inner.instance_seed", "seed"]
    changed = with_key(o, "channels[1].cutoff_hz", 100.0)
    assert [c.cutoff_hz for c in changed.channels] == [250.0, 100.0]
    assert [c.cutoff_hz for c in o.channels] == [250.0, 250.0]
    assert parse_value(o, "channels[0].cutoff_hz", "1e2") == 100.0


def test_parse_value_to_the_field_type():
    o = Outer()
    assert parse_value(o, "inner.rate_hz", "2e3") == 2000.0
    assert parse_value(o, "inner.bits", "12") == 12
    assert parse_value(o, "inner.kind", "b") == "b"
    assert parse_value(o, "joints", "[1, 2]") == [1, 2]
    assert parse_value(o, "joints", "3") == [3]
    assert parse_value(o, "limit", "null") is None
    assert parse_value(o, "limit", "0.5") == 0.5
    assert parse_value(o, "flag", "true") is True
    assert parse_value(o, "name", "quick run") == "quick run"
    for key, text, words in (
        ("inner.bits", "1.5", "not an integer"),
        ("inner.rate_hz", "fast", "not a number"),
        ("inner.kind", "c", "one of a, b"),
        ("joints", "[1, x]", "not an integer"),
        ("flag", "maybe", "boolean"),
    ):
        with pytest.raises(ScenarioKeyError, match=words) as info:
            parse_value(o, key, text)
        assert key in str(info.value)


def test_unknown_and_group_keys_are_clear_errors():
    with pytest.raises(ScenarioKeyError, match=r"inner has no field 'rate'.*rate_hz"):
        parse_value(Outer(), "inner.rate", "1")
    with pytest.raises(ScenarioKeyError, match=r"the scenario has no field 'nope'"):
        with_key(Outer(), "nope", 1)
    with pytest.raises(ScenarioKeyError, match=r"is a group.*inner.rate_hz"):
        parse_value(Outer(), "inner", "1")
    with pytest.raises(ScenarioKeyError, match="not a group"):
        parse_value(Outer(), "seed.x", "1")
    with pytest.raises(ScenarioKeyError, match=r"channels has 2 items"):
        parse_value(Outer(), "channels[2].name", "x")
    with pytest.raises(ScenarioKeyError, match=r"group.*channels\[0\].cutoff_hz"):
        parse_value(Outer(), "channels", "x")
    with pytest.raises(ScenarioKeyError, match="malformed key"):
        parse_value(Outer(), "inner..bits", "1")


def test_every_scenario_key_parses_back_its_own_value():
    """Whatever fields Scenario has, each leaf takes its value back from text."""
    s = Scenario()
    keys = leaf_keys(s)
    assert len(keys) > 10
    for key in keys:
        value = get_key(s, key)
        text = (
            "[" + ", ".join(str(v) for v in value) + "]"
            if isinstance(value, (list, tuple))
            else str(value).lower()
            if isinstance(value, bool)
            else str(value)
        )
        assert parse_value(s, key, text) == value, key


def test_split_values_keeps_brackets():
    assert split_values("qa700, qa3000") == ["qa700", "qa3000"]
    assert split_values("[1],[1,2]") == ["[1]", "[1,2]"]


def test_plan_trials_grid_and_common_seeds():
    spec = StudySpec(
        scenario="quick",
        trials=3,
        set={"joints": "[1]"},
        vary={"triad.preset": ["qa700", "qa3000"], "static.max_steps": ["3", "5"]},
        seed=7,
    )
    tasks = plan_trials(spec)
    assert [t.index for t in tasks] == list(range(12))
    # The first varied key varies slowest.
    assert [t.design["triad.preset"] for t in tasks[::3]] == ["qa700"] * 2 + ["qa3000"] * 2
    assert [t.design["static.max_steps"] for t in tasks[::3]] == [3, 5, 3, 5]
    assert all(t.scenario.joints == [1] for t in tasks)
    assert all(t.scenario.triad.preset == t.design["triad.preset"] for t in tasks)
    # Trial seeds: the study seed and the replicate only.
    for t in tasks:
        expected = np.random.SeedSequence([7, t.replicate]).generate_state(1)[0]
        assert t.seed == int(expected)
    seeds = seed_keys(tasks[0].scenario)
    assert seeds  # the scenario has random seeds to draw
    for key in seeds:
        by_replicate = {}
        for t in tasks:
            by_replicate.setdefault(t.replicate, set()).add(get_key(t.scenario, key))
        # Common random numbers: one value per replicate at every design point ...
        assert all(len(v) == 1 for v in by_replicate.values()), key
        # ... and different replicates draw different values.
        assert len({next(iter(v)) for v in by_replicate.values()}) == 3, key


def test_set_and_varied_seed_keys_are_not_drawn():
    key = seed_keys(Scenario())[0]
    tasks = plan_trials(StudySpec(scenario="quick", trials=2, set={key: "42"}))
    assert [get_key(t.scenario, key) for t in tasks] == [42, 42]


def test_bad_study_arguments_are_clear_errors():
    with pytest.raises(StudySpecError, match="triad.presett"):
        plan_trials(StudySpec(scenario="quick", trials=1, vary={"triad.presett": ["qa700"]}))
    with pytest.raises(StudySpecError, match="'seed' is a column of the results"):
        plan_trials(StudySpec(scenario="quick", trials=1, vary={"seed": ["1", "2"]}))
    with pytest.raises(StudySpecError, match="unknown method"):
        plan_trials(StudySpec(scenario="quick", trials=1, methods=["circle"]))
    # A 2 kHz A/D is no whole number of 1 ms plant steps: refused before anything runs.
    with pytest.raises(StudySpecError, match=r"design point ad.sample_period=0.0005"):
        plan_trials(StudySpec(scenario="quick", trials=1, vary={"ad.sample_period": ["0.0005"]}))


def test_shipped_studies_plan():
    paper = load_study_file("paper")
    assert paper.trials == 10 and len(plan_trials(paper)) == 10
    design = load_study_file("design")
    tasks = plan_trials(design)
    assert len(tasks) == 8 * design.trials and 3 <= design.trials <= 5
    points = {
        (t.design["triad.preset"], t.design["ad.sample_period"], t.design["handle_length_m"])
        for t in tasks
    }
    assert points == {
        (preset, period, length)
        for preset in ("qa700", "qa3000")
        for period in (0.002, 0.0005)
        for length in (0.4, 0.9)
    }
    assert {t.scenario.handle_length_m for t in tasks} == {0.4, 0.9}
    assert all(t.scenario.plant_time_step_s == 0.0005 for t in tasks)
    assert design.methods == ["campaign", "direct"]


def test_rerun_with_other_arguments_is_refused(tmp_path):
    spec = StudySpec(scenario="quick", trials=2)
    prepare_study_folder(str(tmp_path / "s"), spec)
    prepare_study_folder(str(tmp_path / "s"), StudySpec(scenario="quick", trials=2))  # same: ok
    with pytest.raises(StudyFolderError, match=r"trials was 2, now 3"):
        prepare_study_folder(str(tmp_path / "s"), StudySpec(scenario="quick", trials=3))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "file.txt").write_text("x")
    with pytest.raises(StudyFolderError, match="holds no study.json"):
        prepare_study_folder(str(tmp_path / "other"), spec)


def test_study_file_errors_name_file_line_and_column(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(
        "scenario: quick\ntrials: 2\nvary:\n  triad.preset: [qa700]\n  static.stepp: [1]\n"
    )
    with pytest.raises(StudySpecError, match=r"s.yaml, line 5, column 3: --vary .*static.stepp"):
        load_study_file(str(path))
    path.write_text("scenario: quick\ntrails: 2\n")
    with pytest.raises(StudySpecError, match=r"s.yaml, line 2, column 1: unknown key 'trails'"):
        load_study_file(str(path))
    path.write_text("scenario: quick\nmethods: [direct, circle]\n")
    with pytest.raises(StudySpecError, match=r"line 2, column 1: unknown method 'circle'"):
        load_study_file(str(path))


def test_cli_refuses_bad_arguments_before_running(tmp_path, capsys):
    from triadcal.cli import main

    out = str(tmp_path / "s")
    assert (
        main(["study", "--scenario", "quick", "--vary", "triad.presett=qa700", "--out", out]) == 2
    )
    assert "unknown key 'triad.presett'" in capsys.readouterr().err
    assert not os.path.exists(out)  # nothing created
    assert main(["study", "--scenario", "quick", "--set", "joints", "--out", out]) == 2
    assert "--set expects KEY=VALUE" in capsys.readouterr().err
