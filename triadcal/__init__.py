"""triadcal: kinematic calibration of a robot arm from a triaxial
accelerometer and the joint encoders, with a Drake simulation of the rig.

Subpackages: ``triadcal.kinematics`` (DH models, lines, URDF),
``triadcal.formats`` (file formats, one module each),
``triadcal.systems`` (Drake systems of the rig), ``triadcal.diagrams``
(scenarios and the rig's Diagram), ``triadcal.identification`` (the
estimators), and the command line in this folder.

In a source checkout the subpackages' folders stand beside this one, at the
repository's top level, as the project's layout keeps them; an installed
wheel holds them inside the package (pyproject.toml's package-dir). Run from
a checkout, this package's search path takes in those folders, and only
them, so that ``triadcal.systems`` is ``systems/`` either way.
"""

import os as _os

__version__ = "0.2.0"

#: The subpackages that live in the repository's top-level folders.
_TOP_LEVEL_SUBPACKAGES = ("kinematics", "formats", "systems", "diagrams", "identification")


def _source_tree_subpackages() -> None:
    here = _os.path.dirname(_os.path.abspath(__file__))
    root = _os.path.dirname(here)
    if not _os.path.isfile(_os.path.join(root, "pyproject.toml")):
        return  # installed: the subpackages are inside this folder
    if all(_os.path.isdir(_os.path.join(here, name)) for name in _TOP_LEVEL_SUBPACKAGES):
        return
    import importlib.util
    import sys

    class _Finder:
        """Finds triadcal.<name> in the top-level folder <name>/ of the checkout."""

        @staticmethod
        def find_spec(fullname, path=None, target=None):
            prefix, _, name = fullname.partition(".")
            if prefix != __name__ or name not in _TOP_LEVEL_SUBPACKAGES:
                return None
            folder = _os.path.join(root, name)
            return importlib.util.spec_from_file_location(
                fullname,
                _os.path.join(folder, "__init__.py"),
                submodule_search_locations=[folder],
            )

    sys.meta_path.insert(0, _Finder)


_source_tree_subpackages()
