"""Noise schedules and samplers for x0-predicting motion denoisers (the `diffusers` schedulers' maths).

This package knows nothing of skeletons, datasets or text: it adds noise to tensors of any shape
and steps a sampler given the model's prediction of the clean sample.
"""

from both2hands.diffusion.schedule import (
    BETA_SCHEDULES,
    SAMPLERS,
    DiffusionConfig,
    MotionDiffusion,
    Sampler,
)

__all__ = ["BETA_SCHEDULES", "SAMPLERS", "DiffusionConfig", "MotionDiffusion", "Sampler"]
