"""Execute the notebooks headless (nbclient), so their figures are regenerated into ``docs/figures``.

    python scripts/run_notebooks.py                      # both notebooks; figures to docs/figures
    MJAV_FIGURES=/tmp/figs python scripts/run_notebooks.py energy_vs_spl.ipynb

The notebooks stay committed without outputs; only the figures they save are written.
"""
from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def kernel_name() -> str:
    """``python3`` when a kernelspec is installed (ipykernel's wheel ships one); else one made for this interpreter."""
    from jupyter_client.kernelspec import KernelSpecManager

    if "python3" not in KernelSpecManager().find_kernel_specs():
        from ipykernel.kernelspec import install

        prefix = Path(tempfile.mkdtemp(prefix="mjav-kernels-"))
        install(kernel_name="python3", prefix=str(prefix))
        os.environ["JUPYTER_PATH"] = os.pathsep.join([str(prefix / "share" / "jupyter"),
                                                      os.environ.get("JUPYTER_PATH", "")])
    return "python3"


def execute(name: str, timeout: int = 240):
    """Run every cell of ``notebooks/<name>``; raises CellExecutionError naming the first failing cell."""
    import nbclient
    import nbformat

    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name=kernel_name(),
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()
    return nb


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("names", nargs="*", default=sorted(x.name for x in NOTEBOOKS.glob("*.ipynb")))
    for name in p.parse_args(argv).names:
        execute(name)
        print(f"executed {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
