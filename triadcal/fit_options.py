"""The whole-campaign fit's options (`CampaignFitOptions`) from a YAML file
and ``KEY=VALUE`` settings, for ``triadcal identify`` and ``triadcal check``
(``--fit-options FILE --set KEY=VALUE``) and the ``fit.KEY`` keys of
``triadcal study``.

The file is a mapping of option names to values, e.g.::

    held_joints: response      # held joints' motion as their response
    max_iterations: 20

Each value is parsed to the option's declared type by the same typed key
parser as the study's scenario keys (`triadcal.dataclass_keys`); ``--set``
settings are applied after the file, in order. An option of a few named
values takes only those the fit takes (``CHOICES``, e.g. ``loss``: linear,
huber or soft_l1), and every numeric option (rates in Hz, windows in s, prior
standard deviations, counts of iterations) must be positive and finite. An
unknown option, a value of the wrong type or out of its range, or a file
that is not a mapping is refused with a `FitOptionsError` naming the file,
its line and the key.
"""

from __future__ import annotations

import dataclasses
import math

import yaml

from triadcal.dataclass_keys import ScenarioKeyError, parse_value, with_key
from triadcal.identification.campaign.options import CHOICES, CampaignFitOptions


class FitOptionsError(ValueError):
    """A fit-options file or setting is malformed; the message says where."""


#: Every option's name, in field order.
OPTION_NAMES = tuple(f.name for f in dataclasses.fields(CampaignFitOptions))


def _text(node) -> str:
    """A YAML value node as the text the typed parser takes."""
    if isinstance(node, yaml.ScalarNode):
        return node.value
    return yaml.serialize(node, default_flow_style=True).strip()


def _out_of_range(key: str, value) -> str | None:
    """Why ``value`` is out of option ``key``'s range, or None."""
    if key in CHOICES and value not in CHOICES[key]:
        return f"must be one of {', '.join(CHOICES[key])}"
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if number and not (math.isfinite(value) and value > 0):
        return "must be a positive number"
    return None


def set_fit_option(options, key: str, text: str, where: str, prefix: str = ""):
    """A copy of ``options`` (CampaignFitOptions) with option ``key`` set to
    ``text`` parsed to its type. Raises `FitOptionsError` starting with
    ``where`` (e.g. the file, line and column) and naming the key as
    ``prefix + key`` (the study's ``fit.`` keys)."""
    name = prefix + key
    if key not in OPTION_NAMES:
        known = ", ".join(prefix + k for k in OPTION_NAMES)
        raise FitOptionsError(f"{where}: unknown fit option {name!r} (options: {known})")
    shown = f"{name}={text.strip()!r}"
    try:
        value = parse_value(options, key, text)
    except ScenarioKeyError as exc:
        what = str(exc).removeprefix(f"{key}={text.strip()!r}: ")
        raise FitOptionsError(f"{where}: {shown}: {what}") from None
    why = _out_of_range(key, value)
    if why is not None:
        raise FitOptionsError(f"{where}: {shown}: {why}")
    return with_key(options, key, value)


def fit_option_entries(path) -> list[tuple[str, str, str]]:
    """The (key, value text, where) of each entry of the fit-options YAML
    file ``path``, in file order; ``where`` names the file, line and column.
    Raises `FitOptionsError` for a file that is not a YAML mapping."""
    with open(path, encoding="utf-8") as f:
        try:
            root = yaml.compose(f)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f"{path}, line {mark.line + 1}" if mark else str(path)
            raise FitOptionsError(f"{where}: not valid YAML") from None
    if root is None:
        return []
    if not isinstance(root, yaml.MappingNode):
        raise FitOptionsError(f"{path}, line {root.start_mark.line + 1}: expected a mapping")
    entries = []
    for key_node, value_node in root.value:
        mark = key_node.start_mark
        where = f"{path}, line {mark.line + 1}, column {mark.column + 1}"
        entries.append((str(key_node.value), _text(value_node), where))
    return entries


def parse_setting(setting: str) -> tuple[str, str]:
    """``"KEY=VALUE"`` -> ``(KEY, VALUE)``; `FitOptionsError` without ``=``."""
    key, sep, text = setting.partition("=")
    if not sep:
        raise FitOptionsError(f"--set {setting!r}: expected KEY=VALUE")
    return key.strip(), text


def campaign_fit_options(path=None, settings=()) -> CampaignFitOptions:
    """`CampaignFitOptions` from the defaults, then the YAML file ``path``
    (if given), then each ``"KEY=VALUE"`` of ``settings``."""
    options = CampaignFitOptions()
    for key, text, where in fit_option_entries(path) if path is not None else ():
        options = set_fit_option(options, key, text, where)
    for setting in settings:
        key, text = parse_setting(setting)
        options = set_fit_option(options, key, text, f"--set {setting}")
    return options


def changed_options(options) -> dict:
    """The options of ``options`` that differ from the defaults (name ->
    value), in field order."""
    default = CampaignFitOptions()
    return {
        name: getattr(options, name)
        for name in OPTION_NAMES
        if getattr(options, name) != getattr(default, name)
    }
