"""What a study is: a scenario, fixed and varied keys, a number of trials
per design point, the identification methods and a seed; and the trials it
expands to.

A key is a scenario key (``triad.preset``) or, prefixed ``fit.``, an option
of the whole-campaign fit (``fit.held_joints``: a `CampaignFitOptions`
field, parsed and refused by `triadcal.fit_options`), which the trials'
``campaign`` method identifies with.

A design point is one combination of the varied keys' values (their
Cartesian product, the first key varying slowest). Trial ``t`` of a study
with N trials per point is replicate ``t % N`` of point ``t // N``. Every
random seed of the scenario (each int field whose name ends in ``seed``:
the noise, the true robot's errors, the triad instance) is drawn from the
study seed and the replicate only (numpy ``SeedSequence``), unless the study
sets or varies that key: replicate k sees the same robot, triad and noise
seeds at every design point (common random numbers), whatever the order or
the worker the trials run on.

Shipped studies live in ``triadcal/studies/NAME.yaml``.
"""

from __future__ import annotations

import dataclasses
import inspect
import itertools
import json
import os
import zlib
from dataclasses import dataclass, field

import numpy as np
import yaml

from triadcal.dataclass_keys import (
    ScenarioKeyError,
    parse_value,
    seed_keys,
    split_values,
    with_key,
)
from triadcal.diagrams.scenario import Scenario, check_scenario, load_scenario
from triadcal.fit_options import FitOptionsError, set_fit_option
from triadcal.identification.campaign.options import CampaignFitOptions
from triadcal.identification.identify import METHODS

STUDIES_FOLDER = os.path.join(os.path.dirname(__file__), "studies")

#: Result columns a varied key may not be named like.
RESERVED_COLUMNS = ("trial", "point", "replicate", "seed", "method", "error")

#: Keys of a study YAML file.
STUDY_FILE_KEYS = ("scenario", "trials", "methods", "seed", "correct_triad", "set", "vary")

#: Prefix of the keys that are whole-campaign fit options (``fit.loss``).
FIT_KEY_PREFIX = "fit."

#: The identification method the fit options apply to.
FIT_METHOD = "campaign"


def is_fit_key(key: str) -> bool:
    """Whether a study key names a fit option (``fit.KEY``)."""
    return key.startswith(FIT_KEY_PREFIX)


class StudySpecError(ValueError):
    """A study file, key or value is malformed or cannot be simulated.

    ``key`` names the study key at fault when known: ``trials``,
    ``methods``, ``set.KEY`` or ``vary.KEY``.
    """

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclass
class StudySpec:
    """The arguments that decide a study's results.

    scenario: shipped scenario name or scenario YAML file. set: key -> text
    of a value given to every trial. vary: key -> texts of the values to
    compare (insertion order is the grid's order). trials: replicates per
    design point. methods: identification methods run on every trial
    (default: the identification's default). seed: the study seed.
    correct_triad: self-calibrate the triad first
    (``triadcal.identification.calibrate``).
    """

    scenario: str = "default"
    trials: int = 10
    methods: list[str] = field(default_factory=lambda: default_methods())
    seed: int = 0
    correct_triad: bool = False
    set: dict[str, str] = field(default_factory=dict)
    vary: dict[str, list[str]] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Plain JSON-able dict (stored in STUDY/study.json)."""
        return dataclasses.asdict(self)


@dataclass
class TrialTask:
    """One trial: global index, design point index, replicate, trial seed
    (uint32), the design values (key -> value as parsed), the scenario to
    simulate (seeds already drawn) and the ``campaign`` method's fit options
    (None: its defaults)."""

    index: int
    point: int
    replicate: int
    seed: int
    design: dict
    scenario: Scenario
    fit_options: CampaignFitOptions | None = None


def default_methods() -> list[str]:
    """The identification's default method (that of
    ``triadcal.identification.calibrate.calibrate``), as a one-item list."""
    from triadcal.identification.calibrate import calibrate

    return [inspect.signature(calibrate).parameters["method"].default]


def study_names() -> list[str]:
    """Names of the shipped studies."""
    return sorted(f[:-5] for f in os.listdir(STUDIES_FOLDER) if f.endswith(".yaml"))


def load_study_file(name_or_file: str) -> StudySpec:
    """A shipped study by name, or a study YAML file by path.

    Raises ``StudySpecError`` naming the file and the offending key.
    """
    path = name_or_file
    if not os.path.exists(path):
        path = os.path.join(STUDIES_FOLDER, f"{name_or_file}.yaml")
        if not os.path.exists(path):
            raise StudySpecError(
                f"unknown study {name_or_file!r}: not a file, and not one of {study_names()}"
            )
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
        data = yaml.safe_load(text) or {}
        marks = _key_marks(yaml.compose(text))
    except yaml.YAMLError as exc:
        raise StudySpecError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise StudySpecError(f"{path}: expected a mapping of {', '.join(STUDY_FILE_KEYS)}")
    unknown = [k for k in data if k not in STUDY_FILE_KEYS]
    if unknown:
        raise StudySpecError(
            f"{_where(path, marks, str(unknown[0]))}: unknown key {unknown[0]!r}; expected "
            f"{', '.join(STUDY_FILE_KEYS)}"
        )
    spec = StudySpec()
    if "scenario" in data:
        spec.scenario = str(data["scenario"])
        if not os.path.isabs(spec.scenario) and os.path.exists(
            os.path.join(os.path.dirname(path), spec.scenario)
        ):
            spec.scenario = os.path.join(os.path.dirname(path), spec.scenario)
    for key, kind in (("trials", int), ("seed", int), ("correct_triad", bool)):
        if key in data:
            if not isinstance(data[key], kind) or (kind is int and isinstance(data[key], bool)):
                raise StudySpecError(
                    f"{_where(path, marks, key)}: {key} must be {kind.__name__}, got {data[key]!r}"
                )
            setattr(spec, key, data[key])
    if "methods" in data:
        methods = data["methods"]
        if isinstance(methods, str):
            methods = split_values(methods)
        spec.methods = [str(m) for m in methods]
    for key in ("set", "vary"):
        table = data.get(key) or {}
        if not isinstance(table, dict):
            raise StudySpecError(f"{_where(path, marks, key)}: {key} must map keys to values")
        for k, v in table.items():
            if key == "set":
                spec.set[str(k)] = _text(v)
            else:
                values = v if isinstance(v, list) else split_values(str(v))
                spec.vary[str(k)] = [_text(x) for x in values]
    # Check it now, so an error names the file, line and column.
    try:
        plan_trials(spec)
    except StudySpecError as exc:
        raise StudySpecError(f"{_where(path, marks, exc.key)}: {exc}", exc.key) from None
    except ValueError as exc:  # the scenario
        raise StudySpecError(f"{_where(path, marks, 'scenario')}: {exc}") from None
    return spec


def _key_marks(node) -> dict:
    """(line, column), 1-based, of each top-level key of a composed YAML
    mapping and of the keys under ``set`` and ``vary`` (as ``set.KEY``)."""
    marks = {}
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            marks[str(k.value)] = (k.start_mark.line + 1, k.start_mark.column + 1)
            if k.value in ("set", "vary") and isinstance(v, yaml.MappingNode):
                for k2, _ in v.value:
                    marks[f"{k.value}.{k2.value}"] = (
                        k2.start_mark.line + 1,
                        k2.start_mark.column + 1,
                    )
    return marks


def _where(path, marks, key) -> str:
    if key in marks:
        line, column = marks[key]
        return f"{path}, line {line}, column {column}"
    return path


def _text(value) -> str:
    """A YAML value back to the command-line text ``parse_value`` reads."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_text(v) for v in value) + "]"
    return str(value)


def parse_assignment(text: str, option: str) -> tuple[str, str]:
    """``'KEY=VALUE'`` -> ``(KEY, VALUE)``; ``option`` names the CLI option in
    the error."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise StudySpecError(f"{option} expects KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def check_spec(spec: StudySpec) -> None:
    """Raise ``StudySpecError`` for a spec that cannot run."""
    if spec.trials < 1:
        raise StudySpecError(f"trials must be at least 1, got {spec.trials}", "trials")
    if not spec.methods:
        raise StudySpecError("no methods given", "methods")
    for m in spec.methods:
        if m not in METHODS:
            raise StudySpecError(
                f"unknown method {m!r}; expected one of {', '.join(METHODS)}", "methods"
            )
    if len(set(spec.methods)) != len(spec.methods):
        raise StudySpecError(f"a method is repeated in {spec.methods}", "methods")
    for key, values in spec.vary.items():
        if not values or any(v == "" for v in values):
            raise StudySpecError(f"--vary {key}: give values, e.g. {key}=V1,V2", f"vary.{key}")
        if key in spec.set:
            raise StudySpecError(f"key {key!r} is both set and varied", f"vary.{key}")
        if key in RESERVED_COLUMNS:
            raise StudySpecError(
                f"--vary {key}: {key!r} is a column of the results (the replicates already "
                f"draw it); --set it to fix it instead",
                f"vary.{key}",
            )
    if FIT_METHOD not in spec.methods:
        for table, keys in (("set", spec.set), ("vary", spec.vary)):
            for key in filter(is_fit_key, keys):
                raise StudySpecError(
                    f"--{table} {key}: fit options apply to the {FIT_METHOD} method, and the "
                    f"study's methods are {', '.join(spec.methods)}",
                    f"{table}.{key}",
                )


def base_scenario(spec: StudySpec) -> Scenario:
    """The study's scenario with its ``set`` scenario keys applied."""
    scenario = load_scenario(spec.scenario)
    for key, text in spec.set.items():
        if not is_fit_key(key):
            scenario = with_key(scenario, key, _parse(scenario, key, text, "--set"))
    return scenario


def base_fit_options(spec: StudySpec) -> CampaignFitOptions | None:
    """The ``campaign`` method's fit options with the study's ``set`` fit keys
    applied; None when the study neither sets nor varies one (the method's
    defaults)."""
    if not any(map(is_fit_key, [*spec.set, *spec.vary])):
        return None
    options = CampaignFitOptions()
    for key, text in spec.set.items():
        if is_fit_key(key):
            options = _fit_option(options, key, text, "--set")
    return options


def _fit_option(options, key, text, option):
    """``options`` with the fit key ``key`` (``fit.NAME``) set from ``text``."""
    try:
        return set_fit_option(
            options, key.removeprefix(FIT_KEY_PREFIX), text, f"{option} {key}", FIT_KEY_PREFIX
        )
    except FitOptionsError as exc:
        raise StudySpecError(str(exc), f"{option.lstrip('-')}.{key}") from None


def _parse(scenario, key, text, option):
    try:
        return parse_value(scenario, key, text)
    except ScenarioKeyError as exc:
        raise StudySpecError(f"{option} {exc}", f"{option.lstrip('-')}.{key}") from None


def _varied_value(base: Scenario, fit, key: str, text: str):
    """A ``--vary`` value of ``key``, parsed to its scenario field's or fit
    option's type."""
    if not is_fit_key(key):
        return _parse(base, key, text, "--vary")
    name = key.removeprefix(FIT_KEY_PREFIX)
    return getattr(_fit_option(fit, key, text, "--vary"), name)


def design_points(spec: StudySpec, base: Scenario) -> list[tuple[dict, Scenario, object]]:
    """The grid: (key -> value, scenario, fit options or None) per design
    point, the first varied key slowest (the fit options from
    :func:`base_fit_options`). Every point is checked with
    ``check_scenario``."""
    fit = base_fit_options(spec)
    keys = list(spec.vary)
    parsed = [[_varied_value(base, fit, k, text) for text in spec.vary[k]] for k in keys]
    for k, values in zip(keys, parsed):
        shown = [display_value(v) for v in values]
        if len(set(shown)) != len(shown):
            raise StudySpecError(f"--vary {k}: a value is repeated in {shown}", f"vary.{k}")
    points = []
    for combo in itertools.product(*parsed):
        scenario, options = base, fit
        for k, v in zip(keys, combo):
            if is_fit_key(k):
                options = dataclasses.replace(options, **{k.removeprefix(FIT_KEY_PREFIX): v})
            else:
                scenario = with_key(scenario, k, v)
        design = dict(zip(keys, combo))
        label = ", ".join(f"{k}={display_value(v)}" for k, v in design.items()) or "the scenario"
        try:
            check_scenario(scenario, f"design point {label}")
        except ValueError as exc:
            raise StudySpecError(str(exc)) from None
        points.append((design, scenario, options))
    return points


def display_value(value):
    """A design value as stored in the results: scalars as they are, lists
    and tuples as text like ``[1, 2]``, enums by name."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(str(display_value(v)) for v in value) + "]"
    if hasattr(value, "name") and hasattr(value, "value"):
        return value.name
    return value


def trial_seed(study_seed: int, replicate: int) -> int:
    """Seed (uint32) of replicate ``replicate`` of a study with ``study_seed``."""
    return int(np.random.SeedSequence([int(study_seed), int(replicate)]).generate_state(1)[0])


def key_seed(seed: int, key: str) -> int:
    """Seed (uint32) of the scenario seed field ``key`` in a trial with ``seed``."""
    word = zlib.crc32(key.encode("utf-8"))
    return int(np.random.SeedSequence([int(seed), word]).generate_state(1)[0])


def plan_trials(spec: StudySpec) -> list[TrialTask]:
    """Every trial of the study, in index order."""
    check_spec(spec)
    base = base_scenario(spec)
    fixed = set(spec.set) | set(spec.vary)
    drawn = [k for k in seed_keys(base) if k not in fixed]
    tasks = []
    for p, (design, scenario, fit) in enumerate(design_points(spec, base)):
        for r in range(spec.trials):
            seed = trial_seed(spec.seed, r)
            s = scenario
            for k in drawn:
                s = with_key(s, k, key_seed(seed, k))
            tasks.append(
                TrialTask(
                    p * spec.trials + r,
                    p,
                    r,
                    seed,
                    {k: display_value(v) for k, v in design.items()},
                    s,
                    fit,
                )
            )
    return tasks


def scenario_json(scenario: Scenario) -> str:
    """The scenario as canonical JSON text (for the refusal check)."""
    return json.dumps(dataclasses.asdict(scenario), sort_keys=True, default=str)
