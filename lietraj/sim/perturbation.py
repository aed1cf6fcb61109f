"""A perturbed world for a simulation: what a trial changes that the plan does not know (:mod:`.trials`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Perturbation:
    """What a trial changes in the simulated world: ``mass_scale`` (one factor per MuJoCo body, the world's
    first; None: none), the ground's ``friction`` (None: the plan's), a ``push`` (time s, world-frame change
    of the base's linear velocity m/s; None: none), and ``delay_s`` of sensing delay."""

    mass_scale: np.ndarray | None = None
    friction: float | None = None
    push: tuple[float, tuple[float, float, float]] | None = None
    delay_s: float = 0.0
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.friction is not None and not (np.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"a trial's friction must be positive, got {self.friction}")
        if not (np.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ValueError(f"a trial's delay must be >= 0 s, got {self.delay_s}")
        if self.mass_scale is not None and not np.all(np.asarray(self.mass_scale) > 0):
            raise ValueError("a trial's mass factors must be positive")

    def apply(self, model, ground_geoms: np.ndarray) -> None:
        """Scale the MuJoCo ``model``'s masses and inertias and set its ground's friction, in place."""
        if self.mass_scale is not None:
            scale = np.asarray(self.mass_scale, dtype=float)
            if scale.shape != (model.nbody,):
                raise ValueError(f"mass_scale must hold one factor per MuJoCo body ({model.nbody}), got {scale.shape}")
            model.body_mass[:] *= scale
            model.body_inertia[:] *= scale[:, None]
        if self.friction is not None:
            model.geom_friction[ground_geoms, 0] = self.friction
