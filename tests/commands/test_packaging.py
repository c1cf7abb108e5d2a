"""One installed name: the wheel holds the package triadcal only, every
module of the checkout's folders is in it, and no module of the project is
loaded under two names."""

import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest
from support import ROOT

import triadcal

#: The checkout's folders that the wheel maps into the package (pyproject.toml).
FOLDERS = ("triadcal", "kinematics", "formats", "systems", "diagrams", "identification")


def _checkout_modules():
    """Dotted names of every module of the checkout's package folders."""
    names = set()
    for folder in FOLDERS:
        for path in (ROOT / folder).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            names.add(".".join(parts if parts[0] == "triadcal" else ["triadcal", *parts]))
    return names


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    # Built from a copy, so that setuptools' build folder is not left in the
    # checkout.
    source = tmp_path_factory.mktemp("source")
    for name in FOLDERS:
        shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(source),
        ],
        check=True,
    )
    (path,) = out.glob("triadcal-*.whl")
    return zipfile.ZipFile(path)


def test_the_wheel_installs_one_top_level_name(wheel):
    top = {n.split("/")[0] for n in wheel.namelist() if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"triadcal"}


def test_the_wheel_holds_every_module_and_the_data_files(wheel):
    held = {
        n[: -len(".py")].replace("/", ".").removesuffix(".__init__")
        for n in wheel.namelist()
        if n.endswith(".py")
    }
    assert _checkout_modules() <= held, sorted(_checkout_modules() - held)
    names = set(wheel.namelist())
    assert "triadcal/diagrams/scenarios/default.yaml" in names
    assert any(n.startswith("triadcal/studies/") and n.endswith(".yaml") for n in names)


def test_every_module_is_loaded_under_one_name_only():
    import importlib

    for name in sorted(_checkout_modules()):
        if name.endswith("__main__"):
            continue
        importlib.import_module(name)
    for bare in FOLDERS[1:]:
        assert bare not in sys.modules, f"{bare} was imported outside triadcal"
    files = {}
    for name, module in list(sys.modules.items()):
        path = getattr(module, "__file__", None)
        if path and pathlib.Path(path).resolve().is_relative_to(ROOT):
            files.setdefault(pathlib.Path(path).resolve(), set()).add(name)
    twice = {str(p): sorted(n) for p, n in files.items() if len(n) > 1}
    assert not twice, twice


def test_the_version_is_the_package_s_and_the_wheel_s(wheel, capsys):
    from triadcal.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["--version"])
    assert capsys.readouterr().out.strip() == f"triadcal {triadcal.__version__}"
    (metadata,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    assert f"Version: {triadcal.__version__}\n" in wheel.read(metadata).decode()
