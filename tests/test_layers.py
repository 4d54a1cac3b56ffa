"""The layers of softrigid (README; pyproject.toml, [tool.importlinter]): each package imports
only the packages below it. import-linter checks the contract on the package, and is shown to
catch an import that runs up a layer."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "softrigid"

pytest.importorskip("importlinter")

# lint-imports, run in a fresh interpreter (it puts its working folder on sys.path)
LINT = "from importlinter.cli import lint_imports_command; lint_imports_command()"


def lint(config: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", LINT, "--config", str(config), "--no-cache"], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def contract() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def test_the_layers_contract_is_kept():
    res = lint(ROOT / "pyproject.toml", ROOT)
    assert res.returncode == 0 and "BROKEN" not in res.stdout, res.stdout + res.stderr
    assert "KEPT" in res.stdout


def write_contract(path: Path, root: str) -> None:
    """The repository's contract, for a package named ``root``, as an .importlinter (INI) file."""
    c = contract()
    lines = ["[importlinter]", f"root_package = {root}", ""]
    for i, k in enumerate(c["contracts"]):
        layers = [layer.replace("softrigid", root) for layer in k["layers"]]
        lines += [f"[importlinter:contract:{i}]", f"name = {k['name']}", f"type = {k['type']}", "layers ="]
        lines += [f"    {layer}" for layer in layers] + [""]
    path.write_text("\n".join(lines))


@pytest.mark.parametrize("lower, upper", [("design", "io"), ("model", "mechanics"), ("se3", "model"),
                                          ("analysis", "design"), ("mechanics", "app")])
def test_an_import_up_a_layer_breaks_the_contract(tmp_path, lower, upper):
    # a copy of the package under another name (so that the installed one cannot be picked up),
    # with one module of a lower layer importing a higher one
    root = "softrigid_layer_probe"
    shutil.copytree(PACKAGE, tmp_path / root, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (tmp_path / root / lower / "_upward.py").write_text(f"from .. import {upper}  # runs up a layer\n")
    write_contract(tmp_path / ".importlinter", root)
    res = lint(tmp_path / ".importlinter", tmp_path)
    assert res.returncode != 0, res.stdout + res.stderr
    assert "BROKEN" in res.stdout
    assert f"{root}.{lower}._upward -> {root}.{upper}" in res.stdout


def test_no_layer_above_the_model_tests_the_joint_type():
    # joints dispatch themselves (rest_length, nominal_value, with_nominal_value, planar_stiffness, ...);
    # softrigid.mechanics compiles them and is left out here
    import re

    pattern = re.compile(r"isinstance\([^)]*\b(SoftJoint|RevoluteJoint)\b")
    found = [f"{path.relative_to(PACKAGE)}:{i}" for layer in ("analysis", "design", "export", "io", "app")
             for path in sorted((PACKAGE / layer).rglob("*.py"))
             for i, line in enumerate(path.read_text().splitlines(), start=1) if pattern.search(line)]
    assert not found, found
