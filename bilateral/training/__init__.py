"""Training of the bilateral model: objectives per phase and the accelerate loop."""

from bilateral.training.loop import PHASES, train

__all__ = ["PHASES", "train"]
