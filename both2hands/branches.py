"""Body branches: plug-ins that turn body motion into hands, found through entry points.

A body branch maps each body motion to axis-angle hands at the motion's own frames. Packages
register one under the entry-point group ``both2hands.body_branches``; the name is the entry
point's name and its value an object (usually a class) with ``from_pretrained(checkpoint)``, or
a callable taking ``checkpoint`` that returns the branch. ``both2hands`` never imports a branch
package itself: the dependency runs from the plug-in to us.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from both2hands.motion import Motion

__all__ = ["ENTRY_POINT_GROUP", "BodyBranch", "available_body_branches", "load_body_branch"]

ENTRY_POINT_GROUP = "both2hands.body_branches"


@runtime_checkable
class BodyBranch(Protocol):
    """What the pipeline needs of a body branch."""

    name: str
    fps: float
    """Frame rate the branch expects; the pipeline resamples motions to it."""

    def hand_poses(
        self, motions: Sequence[Motion], *, num_samples: int = 1, seed: int = 0
    ) -> list[np.ndarray]:
        """For each motion, (num_samples, frames, 30, 3) axis-angle hands (SMPL-H order) at the motion's own frames."""
        ...


def _entry_points() -> dict[str, EntryPoint]:
    return {point.name: point for point in entry_points(group=ENTRY_POINT_GROUP)}


def available_body_branches() -> list[str]:
    """Return the names of the installed body branches, sorted."""
    return sorted(_entry_points())


def load_body_branch(name: str, checkpoint: str | Path | None = None) -> BodyBranch:
    """Return the installed body branch ``name``, loaded from ``checkpoint`` (None: its default).

    Raises:
        ValueError: no branch of that name is installed (the message lists the installed ones),
            or the plug-in does not provide a ``BodyBranch``.
    """
    points = _entry_points()
    if name not in points:
        installed = ", ".join(sorted(points)) or "none"
        raise ValueError(
            f"unknown body branch {name!r}; installed body branches ({ENTRY_POINT_GROUP} entry "
            f"points): {installed}."
        )
    target = points[name].load()
    factory = getattr(target, "from_pretrained", target)
    branch = factory(checkpoint)
    if not isinstance(branch, BodyBranch):
        raise ValueError(
            f"body branch {name!r} ({points[name].value}) returned {type(branch).__name__}, "
            "which lacks the BodyBranch attributes name, fps and hand_poses."
        )
    return branch
