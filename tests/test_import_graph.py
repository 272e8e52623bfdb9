"""The package's layering: no import cycles between modules of mjav/ and train/, and mjav never imports train."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import import_graph  # noqa: E402


def test_no_cycles_and_the_library_never_imports_the_scripts() -> None:
    graph = import_graph.module_graph()
    assert "mjav.rl.ppo" in graph and "train.ppo" in graph, "the graph reads both trees"
    assert import_graph.cycles(graph) == []
    assert import_graph.layering_faults(graph) == []


def test_the_checks_can_fail(tmp_path: Path) -> None:
    """A cycle through a deferred import and an mjav -> train import are both found."""
    for package in ("mjav", "train"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "mjav" / "a.py").write_text("from mjav import b\n")
    (tmp_path / "mjav" / "b.py").write_text("def f():\n    from mjav.a import x\n    from train.ppo import main\n")
    (tmp_path / "train" / "ppo.py").write_text("import os\n")
    graph = import_graph.module_graph(tmp_path)
    assert graph["mjav.a"] == {"mjav.b"} and graph["mjav.b"] == {"mjav.a", "train.ppo"}
    assert import_graph.cycles(graph) == [["mjav.a", "mjav.b"]]
    assert import_graph.layering_faults(graph) == [("mjav.b", "train.ppo")]


#: what mjav.acoustics may import: itself, the scenes, and the package's base modules (no sensor, suite, rl)
ACOUSTICS_MAY_IMPORT = ("mjav.acoustics", "mjav.scenes", "mjav.cache", "mjav.errors", "mjav.parallel", "mjav.paths")


def _above_acoustics(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted((src, dst) for src, dsts in graph.items() if src.split(".")[:2] == ["mjav", "acoustics"]
                  for dst in dsts if not any(dst == m or dst.startswith(m + ".") for m in ACOUSTICS_MAY_IMPORT))


def test_the_acoustics_import_only_scenes_level_modules() -> None:
    """mjav.acoustics.validate imported the binaural sensor (mjav.sensors.audio, .head): it is now
    scripts/validate_acoustics.py; the bake points need only the scenes' navgrid and goal candidates."""
    graph = import_graph.module_graph()
    assert "mjav.acoustics.points" in graph and "mjav.acoustics.bake" in graph
    assert _above_acoustics(graph) == []


def test_the_acoustics_check_can_fail() -> None:
    graph = {"mjav.acoustics.bake": {"mjav.scenes.navgrid", "mjav.cache"}, "mjav.acoustics.x": {"mjav.sensors.audio"},
             "mjav.acousticsy": {"mjav.suite"}}
    assert _above_acoustics(graph) == [("mjav.acoustics.x", "mjav.sensors.audio")]
