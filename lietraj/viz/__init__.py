"""Seeing results: a self-contained HTML 3D player, the live meshcat viewer, and plots.

Submodules are imported on first use (meshcat and matplotlib are slow to import).
"""

from __future__ import annotations

from typing import Any

__all__ = ["write_html", "show_live", "plot_result"]


def __getattr__(name: str) -> Any:
    if name in ("write_html", "show_live"):
        from lietraj.viz import player

        return getattr(player, name)
    if name == "plot_result":
        from lietraj.viz import plots

        return plots.plot_result
    raise AttributeError(f"module 'lietraj.viz' has no attribute {name!r}")
