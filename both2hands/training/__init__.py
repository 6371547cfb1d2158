"""Training of BOTH2Hands on accelerate: configs, feature windows, objectives and the loop."""

from both2hands.training.config import (
    STAGE2_FIELDS,
    BlendLossConfig,
    DataConfig,
    OptimConfig,
    Stage1Config,
    Stage2Config,
    TrainConfig,
    load_train_config,
)
from both2hands.training.data import FeatureBank, FeatureBatch
from both2hands.training.loop import check_init_from, train
from both2hands.training.run import TrainingRun

__all__ = [
    "STAGE2_FIELDS",
    "BlendLossConfig",
    "DataConfig",
    "FeatureBank",
    "FeatureBatch",
    "OptimConfig",
    "Stage1Config",
    "Stage2Config",
    "TrainConfig",
    "TrainingRun",
    "check_init_from",
    "load_train_config",
    "train",
]
