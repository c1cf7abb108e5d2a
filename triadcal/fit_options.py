"""The whole-campaign fit's options (`CampaignFitOptions`) from a YAML file
and ``KEY=VALUE`` settings, for ``triadcal identify --fit-options FILE
--set KEY=VALUE``.

The file is a mapping of option names to values, e.g.::

    held_joints: response      # held joints' motion as their response
    max_iterations: 20

Each value is parsed to the option's declared type by the same typed key
parser as the study's scenario keys (`triadcal.dataclass_keys`); ``--set``
settings are applied after the file, in order. An unknown option, a value of
the wrong type or a file that is not a mapping is refused with a
`FitOptionsError` naming the file, its line and the key.
"""

from __future__ import annotations

import yaml

from triadcal.dataclass_keys import ScenarioKeyError, leaf_keys, parse_value, with_key
from triadcal.identification.campaign.options import CampaignFitOptions


class FitOptionsError(ValueError):
    """A fit-options file or setting is malformed; the message says where."""


def _text(node) -> str:
    """A YAML value node as the text the typed parser takes."""
    if isinstance(node, yaml.ScalarNode):
        return node.value
    return yaml.serialize(node, default_flow_style=True).strip()


def _apply(options, key: str, text: str, where: str):
    if key not in leaf_keys(options):
        raise FitOptionsError(
            f"{where}: unknown fit option {key!r} (options: {', '.join(leaf_keys(options))})"
        )
    try:
        return with_key(options, key, parse_value(options, key, text))
    except ScenarioKeyError as exc:
        raise FitOptionsError(f"{where}: {exc}") from None


def campaign_fit_options(path=None, settings=()) -> CampaignFitOptions:
    """`CampaignFitOptions` from the defaults, then the YAML file ``path``
    (if given), then each ``"KEY=VALUE"`` of ``settings``."""
    options = CampaignFitOptions()
    if path is not None:
        with open(path, encoding="utf-8") as f:
            try:
                root = yaml.compose(f)
            except yaml.YAMLError as exc:
                mark = getattr(exc, "problem_mark", None)
                where = f"{path}, line {mark.line + 1}" if mark else str(path)
                raise FitOptionsError(f"{where}: not valid YAML") from None
        if root is not None and not isinstance(root, yaml.MappingNode):
            raise FitOptionsError(f"{path}, line {root.start_mark.line + 1}: expected a mapping")
        for key_node, value_node in root.value if root is not None else ():
            mark = key_node.start_mark
            where = f"{path}, line {mark.line + 1}, column {mark.column + 1}"
            options = _apply(options, str(key_node.value), _text(value_node), where)
    for setting in settings:
        key, sep, text = setting.partition("=")
        if not sep:
            raise FitOptionsError(f"--set {setting!r}: expected KEY=VALUE")
        options = _apply(options, key.strip(), text, f"--set {setting}")
    return options
