"""The named training presets, re-exported from their home ``mjav.rl.presets`` (agents and budgets)."""
from __future__ import annotations

from mjav.rl.presets import AGENTS, BUDGETS

__all__ = ["AGENTS", "BUDGETS"]
