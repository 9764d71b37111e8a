"""The import floors of the README's architecture picture, checked two ways:

- a floor's modules imported in a fresh interpreter must not load what the floor forbids
  (sys.modules afterwards), which catches what a module pulls in through others;
- no import statement in a package's files, at the top or inside a function, names a forbidden
  package (the lazy imports a fresh import would not run).

Floors, bottom up: dataio (the file layer: atomic writes, dataset formats, the typed-TOML loader,
progress); robot_hal (the robot contract; its config files are read with dataio's loader); sim (the twin) and
msarnn (the policy); studies (scenarios, runner, reports); the CLI (msarnn/cli*.py), scripts and
benchmarks, which wire everything.
"""
from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: package → top-level packages none of its files may import (the CLI is the one wiring place)
FORBIDDEN = {
    "dataio": {"torch", "pybullet", "robot_hal", "sim", "msarnn", "studies"},
    "robot_hal": {"torch", "sim", "msarnn", "studies"},
    "sim": {"msarnn", "studies"},
    "msarnn": {"sim", "pybullet", "studies"},
    "studies": {"msarnn"},
}
#: files allowed to wire the floors together, with the reason
WIRING = {"msarnn/cli.py": "the command line wires every floor",
          "msarnn/cli_data.py": "the command line: collect, view, export-dataset, ...",
          "msarnn/cli_studies.py": "the command line: eval, sweep, report, look, demo, ...",
          "msarnn/argtypes.py": "the command line's option types"}


def _modules(package: str) -> list[str]:
    out = []
    for f in sorted((ROOT / package).rglob("*.py")):
        rel = f.relative_to(ROOT).as_posix()
        if rel in WIRING:
            continue
        out.append(rel[:-3].replace("/", ".").removesuffix(".__init__"))
    return out


def _imported_packages(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_file_of_a_floor_names_a_package_above_or_beside_it(package):
    bad = []
    for f in sorted((ROOT / package).rglob("*.py")):
        rel = f.relative_to(ROOT).as_posix()
        hit = _imported_packages(f) & FORBIDDEN[package]
        if hit and rel not in WIRING:
            bad.append(f"{rel} imports {sorted(hit)}")
    assert not bad, "\n".join(bad)


def _loaded_after_import(modules: list[str]) -> list[str]:
    """The top-level packages in sys.modules after importing `modules` in one fresh interpreter."""
    code = ("import importlib, json, sys\n"
            f"for m in {json.dumps(modules)}:\n"
            "    importlib.import_module(m)\n"
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})), flush=True)\n"
            "import os; os._exit(0)\n")  # skip interpreter teardown: what it loaded is already known
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, text=True, capture_output=True, timeout=1200)
    assert proc.returncode == 0, f"importing {modules} failed:\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_a_floor_imported_alone_loads_nothing_it_must_not(package):
    """Every module of the package, imported in one fresh interpreter (the AST test above names the
    file when this fails)."""
    loaded = set(_loaded_after_import(_modules(package)))
    assert not loaded & FORBIDDEN[package], f"importing {package} loads {sorted(loaded & FORBIDDEN[package])}"
