"""Both notebooks run headless end to end (nbclient, kernel ``python3``); a failing cell fails the test."""
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def _load_runner():
    """``scripts/run_notebooks.py``: the one place that knows how to execute a notebook headless."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_notebooks", NOTEBOOKS.parent / "scripts" / "run_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def runner():
    return _load_runner()


def _run(name: str, runner):
    return runner.execute(name)


def _text(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            out.append(o.get("text", ""))
            out.extend(str(v) for k, v in o.get("data", {}).items() if k.startswith("text/"))
    return "\n".join(out)


def test_energy_vs_spl_notebook(runner, tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_FIGURES", str(tmp_path))  # leave docs/figures alone
    nb = _run("energy_vs_spl.ipynb", runner)
    text = _text(nb)
    assert "| Task | Sensor modality | Success | SPL |" in text
    assert "| Task | Agent | Success | SPL | depth on-rate | depth requests per action" in text
    assert "Pareto-optimal:" in text
    assert (tmp_path / "energy_vs_spl.png").stat().st_size > 10_000


def test_sensor_scheduling_notebook(runner, monkeypatch):
    monkeypatch.delenv("MJAV_CHECKPOINT", raising=False)
    nb = _run("sensor_scheduling.ipynb", runner)
    text = _text(nb)
    assert "audiopointgoal_scheduled in furnished_rooms, policy scheduler" in text
    images = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    assert images >= 3  # timeline, map, depth frames


def test_notebooks_are_committed_without_outputs():
    for path in NOTEBOOKS.glob("*.ipynb"):
        nb = nbformat.read(path, as_version=4)
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), f"{path.name} has outputs"


if sys.platform == "win32":  # pragma: no cover - the kernels' subprocesses are POSIX-tested only
    pytestmark = pytest.mark.skip("notebook execution is tested on POSIX")
