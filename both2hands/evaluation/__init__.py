"""Evaluation: metrics of generated hands, the trained evaluator and the evaluation protocol.

See docs/evaluation.md. Modules: ``metrics`` (R-precision, FID/FHD, MM-Dist, Diversity,
MultiModality, confidence intervals), ``pose_metrics`` (L2, MPJRE), ``gestures`` (the finger-curl
gesture classifier), ``shape_requests`` (gesture accuracy against the texts), ``features`` and
``networks`` (the evaluator's inputs and networks), ``evaluator`` (the trained evaluator and its
folder), ``training`` (``train_evaluator``), ``generation`` (batched branch outputs),
``protocol`` (``run_protocol``).
"""

from both2hands.evaluation.evaluator import (
    DEFAULT_EVALUATOR_PATH,
    EvaluatorError,
    HandMotionEvaluator,
)
from both2hands.evaluation.gestures import (
    GESTURE_NAMES,
    classify_gestures,
    confusion_matrix,
    gesture_accuracy,
    gesture_features,
)
from both2hands.evaluation.metrics import (
    GaussianStats,
    compact_pairs,
    diversity,
    euclidean_distances,
    frechet_distance,
    gaussian_stats,
    mean_ci95,
    multimodal_distance,
    multimodality,
    multimodality_of_pairs,
    multimodality_pairs,
    r_precision,
)
from both2hands.evaluation.networks import EvaluatorConfig
from both2hands.evaluation.pose_metrics import hand_pose_l2, mpjre_6d_scaled, mpjre_degrees
from both2hands.evaluation.protocol import (
    METRICS,
    ROWS,
    ProtocolConfig,
    ProtocolResult,
    format_table,
    run_protocol,
)
from both2hands.evaluation.shape_requests import requested_shape_accuracy, shape_requests
from both2hands.evaluation.training import (
    EvaluatorTrainingConfig,
    retrieval_validity,
    train_evaluator,
)

__all__ = [
    "DEFAULT_EVALUATOR_PATH",
    "GESTURE_NAMES",
    "METRICS",
    "ROWS",
    "EvaluatorConfig",
    "EvaluatorError",
    "EvaluatorTrainingConfig",
    "GaussianStats",
    "HandMotionEvaluator",
    "ProtocolConfig",
    "ProtocolResult",
    "classify_gestures",
    "compact_pairs",
    "confusion_matrix",
    "diversity",
    "euclidean_distances",
    "format_table",
    "frechet_distance",
    "gaussian_stats",
    "gesture_accuracy",
    "gesture_features",
    "hand_pose_l2",
    "mean_ci95",
    "mpjre_6d_scaled",
    "mpjre_degrees",
    "multimodal_distance",
    "multimodality",
    "multimodality_of_pairs",
    "multimodality_pairs",
    "r_precision",
    "requested_shape_accuracy",
    "retrieval_validity",
    "run_protocol",
    "shape_requests",
    "train_evaluator",
]
