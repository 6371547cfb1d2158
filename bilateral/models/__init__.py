"""The bilateral networks (modules only: they predict, training owns the losses and loops)."""

from bilateral.models.autoencoder import MLPAutoencoder
from bilateral.models.backbone import (
    BaselineHandNetwork,
    BilateralHandNetwork,
    StageOneOutput,
    build_stage_one,
)
from bilateral.models.discriminator import MotionDiscriminator
from bilateral.models.memory import SlotMemory, SpatialResidualMemory, TemporalMotionMemory

__all__ = [
    "BaselineHandNetwork",
    "BilateralHandNetwork",
    "MLPAutoencoder",
    "MotionDiscriminator",
    "SlotMemory",
    "SpatialResidualMemory",
    "StageOneOutput",
    "TemporalMotionMemory",
    "build_stage_one",
]
