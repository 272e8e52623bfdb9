"""Both notebooks run headless end to end (nbclient, kernel ``python3``); a failing cell fails the test."""
import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def _kernel_name(tmp_path_factory) -> str:
    """``python3`` when a kernelspec is installed (ipykernel's wheel ships one); else one for this interpreter."""
    from jupyter_client.kernelspec import KernelSpecManager

    if "python3" in KernelSpecManager().find_kernel_specs():
        return "python3"
    from ipykernel.kernelspec import install

    prefix = tmp_path_factory.mktemp("kernels")
    install(kernel_name="python3", prefix=str(prefix))
    os.environ["JUPYTER_PATH"] = os.pathsep.join([str(prefix / "share" / "jupyter"), os.environ.get("JUPYTER_PATH", "")])
    return "python3"


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    return _kernel_name(tmp_path_factory)


def _run(name: str, kernel: str, timeout: int = 240):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name=kernel,
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()  # raises CellExecutionError naming the cell on the first error
    return nb


def _text(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            out.append(o.get("text", ""))
            out.extend(str(v) for k, v in o.get("data", {}).items() if k.startswith("text/"))
    return "\n".join(out)


def test_energy_vs_spl_notebook(kernel, tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_FIGURES", str(tmp_path))  # leave docs/figures alone
    nb = _run("energy_vs_spl.ipynb", kernel)
    text = _text(nb)
    assert "| Task | Sensor modality | Success | SPL |" in text
    assert "| Task | Agent | Success | SPL | depth on-rate | depth requests per action" in text
    assert "Pareto-optimal:" in text
    assert (tmp_path / "energy_vs_spl.png").stat().st_size > 10_000


def test_sensor_scheduling_notebook(kernel, monkeypatch):
    monkeypatch.delenv("MJAV_CHECKPOINT", raising=False)
    nb = _run("sensor_scheduling.ipynb", kernel)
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
