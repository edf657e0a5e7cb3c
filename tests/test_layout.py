"""The tree's layout: who may import whom, and what the wheel carries.

The source tree keeps procs/ and tools/ at the top; installed, they are swingstrike.procs and
swingstrike.tools (pyproject.toml's package-dir). These tests read the imports of every module
(ast, so a lazy import inside a function counts too) and build the wheel from a copy of the
tree.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import REPO

# where each installed package's modules are in the source tree
ROOTS = {"swingstrike": REPO / "swingstrike", "swingstrike.procs": REPO / "procs",
         "swingstrike.tools": REPO / "tools"}
# the pipeline: what learns the stand only from a tape and calibration (the wall)
PIPELINE_PROCS = ("grabber", "tracker", "estimator", "planner", "sequencer")
PIPELINE_PACKAGES = ("swingstrike.vision", "swingstrike.estimation", "swingstrike.planning",
                     "swingstrike.arm", "swingstrike.grabber", "swingstrike.runtime")
# Imports of the simulator by the pipeline that are still there, each to be removed by the
# honest stand's work. The list must shrink, never grow: the test fails on a new one and on
# one that is gone but still listed. (Empty: the pipeline knows the stand only through the
# stand description, swingstrike.stand.)
KNOWN_PIPELINE_SIM_IMPORTS: set[tuple[str, str]] = set()
# The one module the simulator's camera and the vision loop share: the camera model.
SHARED_CAMERA_MODEL = "swingstrike.camera_model"


def modules() -> Iterator[tuple[str, Path]]:
    """(dotted name, file) of every module of the installed package, from the source tree."""
    for pkg, root in ROOTS.items():
        for path in sorted(root.rglob("*.py")):
            parts = [p for p in path.relative_to(root).with_suffix("").parts if p != "__init__"]
            yield ".".join([pkg, *parts]), path


def imported(path: Path) -> set[str]:
    """Every swingstrike module or name ``path`` imports, wherever the import statement is."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return {name for name in out if name.split(".")[0] == "swingstrike"}


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _library() -> Iterator[tuple[str, Path]]:
    """The library: swingstrike minus procs, tools and the ``python -m swingstrike`` shim."""
    for name, path in modules():
        if not (_under(name, "swingstrike.procs") or _under(name, "swingstrike.tools")
                or name == "swingstrike.__main__"):
            yield name, path


def test_the_tree_has_procs_and_tools_at_the_top_and_none_inside_the_package() -> None:
    assert (REPO / "procs" / "tracker.py").is_file() and (REPO / "tools" / "cli.py").is_file()
    assert not (REPO / "swingstrike" / "procs").exists()
    assert not (REPO / "swingstrike" / "tools").exists()
    names = dict(modules())
    assert "swingstrike.procs.sequencer" in names and "swingstrike.tools.bench.realtime" in names


def test_the_library_never_imports_procs_or_tools() -> None:
    bad = [(name, imp) for name, path in _library() for imp in imported(path)
           if _under(imp, "swingstrike.procs") or _under(imp, "swingstrike.tools")]
    assert bad == []


def test_benchmarks_and_fakes_are_not_in_the_library() -> None:
    stray = [name for name, _ in _library() if name.rsplit(".", 1)[-1].startswith(
        ("bench", "fake", "synthetic", "plot"))]
    assert stray == []
    assert not [p.name for p in (REPO / "procs").glob("fake*.py")]


def _module_of(name: str, known: dict[str, Path]) -> str:
    """The module an imported name lives in (swingstrike.sim.config.StandConfig -> ...config)."""
    while name not in known and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def test_the_pipeline_imports_the_simulator_only_where_still_known() -> None:
    known = dict(modules())
    pipeline = {name for name in known if any(_under(name, p) for p in PIPELINE_PACKAGES)}
    pipeline |= {f"swingstrike.procs.{p}" for p in PIPELINE_PROCS}
    found = {(name, _module_of(imp, known)) for name in sorted(pipeline)
             for imp in imported(known[name]) if _under(imp, "swingstrike.sim")}
    assert found == KNOWN_PIPELINE_SIM_IMPORTS


def test_the_pipeline_never_imports_the_evaluation() -> None:
    """Evaluation judges trials by the simulator's truth: nothing that decides may use it."""
    known = dict(modules())
    pipeline = {name for name in known if any(_under(name, p) for p in PIPELINE_PACKAGES)}
    pipeline |= {f"swingstrike.procs.{p}" for p in PIPELINE_PROCS}
    found = {(name, imp) for name in sorted(pipeline) for imp in imported(known[name])
             if _under(imp, "swingstrike.evaluation")}
    assert "swingstrike.evaluation.trials" in known and found == set()


def test_the_simulator_and_the_vision_loop_share_only_the_camera_model() -> None:
    vision_to_sim = [(n, i) for n, p in modules() if _under(n, "swingstrike.vision")
                     for i in imported(p) if _under(i, "swingstrike.sim")]
    sim_to_vision = {i for n, p in modules() if _under(n, "swingstrike.sim")
                     for i in imported(p) if _under(i, "swingstrike.vision")}
    assert vision_to_sim == []
    assert {i for i in sim_to_vision if not _under(i, SHARED_CAMERA_MODEL)} == set()


def test_no_module_finds_the_source_tree_through_its_own_file() -> None:
    users = [name for name, path in modules() if "__file__" in path.read_text()]
    assert users == []


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    """The wheel built (offline, no dependencies) from a copy of the tracked tree."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md", "launch.toml"):
        shutil.copy2(REPO / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("swingstrike", "procs", "tools", "schemas"):
        shutil.copytree(REPO / name, src / name, symlinks=True, ignore=ignore)
    out = tmp_path_factory.mktemp("wheel")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                           "--no-build-isolation", "--no-index", "-q", "-w", str(out), str(src)],
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout + done.stderr
    (path,) = out.glob("swingstrike-*.whl")
    return zipfile.ZipFile(path)


def test_the_wheel_carries_procs_tools_the_launch_file_and_the_schemas(
        wheel: zipfile.ZipFile) -> None:
    names = set(wheel.namelist())
    for proc in ("recorder", "sim_stand", *PIPELINE_PROCS):
        assert f"swingstrike/procs/{proc}.py" in names
    assert {"swingstrike/tools/cli.py", "swingstrike/tools/bench/realtime.py",
            "swingstrike/resources.py"} <= names
    tops = {n.split("/")[0] for n in names}
    assert {"procs", "tools", "fakes", "tests"}.isdisjoint(tops), tops
    # the packaged launch file is the default stand itself, not a link to the checkout
    assert wheel.read("swingstrike/data/launch.toml") == (REPO / "launch.toml").read_bytes()
    protos = sorted(p.relative_to(REPO / "schemas").as_posix()
                    for p in (REPO / "schemas").rglob("*.proto"))
    assert protos and all(f"swingstrike/data/schemas/{p}" in names for p in protos)
    assert wheel.read("swingstrike/data/stand.toml") == (
        REPO / "swingstrike" / "data" / "stand.toml").read_bytes()
    entry = wheel.read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "swingstrike = swingstrike.tools.cli:main" in entry
