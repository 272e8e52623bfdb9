"""``mjav-eval`` as a script: ``python -m train.eval RUN_FOLDER ...``; see ``mjav.rl.cli``.

The evaluation code lives in the library (``mjav.rl.evaluation``); the names below are re-exported from
their former home here, for scripts and notebooks that import them from ``train.eval``.
"""
from __future__ import annotations

from mjav.rl.cli import eval_main as main
from mjav.rl.evaluation import (TABLE_HEADER, build_policy, evaluate, mean_metrics, scene_counts,  # noqa: F401
                                sensor_modality, table_row)

if __name__ == "__main__":
    raise SystemExit(main())
