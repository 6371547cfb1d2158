"""Distribution and retrieval metrics of the text-to-motion protocol (Guo et al.; BOTH2Hands §5).

Every function takes plain feature arrays (numpy or torch, float64 internally) so that it can be
tested with hand-computed values; the evaluator that produces the features lives elsewhere.
Random choices take a ``numpy.random.Generator`` so results are reproducible. Confidence intervals
over replications use Student's t (``t_critical``, ``mean_ci95``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

__all__ = [
    "FHD_WINDOW",
    "FHD_WINDOW_STRIDE",
    "TIE_TOLERANCE",
    "GaussianStats",
    "compact_pairs",
    "diversity",
    "euclidean_distances",
    "frechet_distance",
    "gaussian_stats",
    "mean_ci95",
    "multimodal_distance",
    "multimodality",
    "multimodality_of_pairs",
    "multimodality_pairs",
    "r_precision",
    "t_critical",
    "wasserstein_1d",
    "window_features",
]


TIE_TOLERANCE = 1e-5
"""Distances within this fraction of the own motion's (at least 1) count as tied in R-precision:
identical motions embedded in different batches or thread counts differ by float rounding."""
FHD_WINDOW = 32
"""Frames of a windowed-FHD window (about a second at 30 fps)."""
FHD_WINDOW_STRIDE = 16
"""Frames between the starts of consecutive windowed-FHD windows."""


def _as_array(features: np.ndarray | torch.Tensor) -> np.ndarray:
    if isinstance(features, torch.Tensor):
        return features.detach().cpu().double().numpy()
    return np.asarray(features, dtype=np.float64)


def _check_matrix(features: np.ndarray, name: str, minimum: int = 1) -> None:
    if features.ndim != 2 or features.shape[0] < minimum:
        raise ValueError(
            f"{name} must have shape (samples, dim) with at least {minimum} samples, "
            f"got {features.shape}."
        )


@dataclass(frozen=True)
class GaussianStats:
    """Mean ``(dim,)`` and covariance ``(dim, dim)`` of a feature set, as FID compares them."""

    mean: np.ndarray
    covariance: np.ndarray


def gaussian_stats(features: np.ndarray | torch.Tensor) -> GaussianStats:
    """Return the mean and unbiased covariance of ``features`` ``(samples, dim)``."""
    features = _as_array(features)
    _check_matrix(features, "features", minimum=2)
    return GaussianStats(mean=features.mean(0), covariance=np.cov(features, rowvar=False, ddof=1))


def _psd_sqrt(matrix: np.ndarray) -> np.ndarray:
    values, vectors = np.linalg.eigh((matrix + matrix.T) / 2)
    return (vectors * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T


def frechet_distance(
    first: GaussianStats | np.ndarray | torch.Tensor,
    second: GaussianStats | np.ndarray | torch.Tensor,
) -> float:
    """Return the Fréchet distance between two Gaussians (FID, FHD), in squared feature units.

    ``d² = ||μ₁ − μ₂||² + Tr(Σ₁ + Σ₂ − 2 (Σ₁ Σ₂)^½)`` (Heusel et al. 2017, eq. 6).
    Feature sets ``(samples, dim)`` are summarised with ``gaussian_stats`` first. The trace of
    the square root is ``Σ √λ`` over the eigenvalues of the symmetric ``Σ₁^½ Σ₂ Σ₁^½``,
    which has the spectrum of ``Σ₁ Σ₂``, so no complex round-off appears.
    """
    first = first if isinstance(first, GaussianStats) else gaussian_stats(first)
    second = second if isinstance(second, GaussianStats) else gaussian_stats(second)
    if first.mean.shape != second.mean.shape:
        raise ValueError(f"Feature sizes differ: {first.mean.shape[0]} and {second.mean.shape[0]}.")
    root = _psd_sqrt(first.covariance)
    product = root @ second.covariance @ root
    trace_sqrt = np.sqrt(np.clip(np.linalg.eigvalsh((product + product.T) / 2), 0.0, None)).sum()
    mean_term = float(np.sum((first.mean - second.mean) ** 2))
    trace_term = float(np.trace(first.covariance) + np.trace(second.covariance) - 2 * trace_sqrt)
    return mean_term + max(trace_term, 0.0)


def euclidean_distances(
    first: np.ndarray | torch.Tensor, second: np.ndarray | torch.Tensor
) -> np.ndarray:
    """Return the ``(n, m)`` Euclidean distances of rows of ``first`` and ``second``.

    ``first`` is ``(n, dim)`` and ``second`` ``(m, dim)``.
    """
    first, second = _as_array(first), _as_array(second)
    squared = (
        np.sum(first**2, axis=1)[:, None]
        + np.sum(second**2, axis=1)[None, :]
        - 2 * first @ second.T
    )
    return np.sqrt(np.clip(squared, 0.0, None))


def r_precision(
    text_features: np.ndarray | torch.Tensor,
    motion_features: np.ndarray | torch.Tensor,
    rng: np.random.Generator,
    batch_size: int = 32,
    top_k: int = 3,
) -> np.ndarray:
    """Return top-1 … top-``top_k`` R-precision ``(top_k,)`` of paired text and motion features.

    Row ``i`` of ``text_features`` ``(n, dim)`` describes row ``i`` of ``motion_features``.
    Pairs are shuffled with ``rng`` and cut into batches of ``batch_size`` (an incomplete last
    batch is dropped, as in Guo et al.); in each batch every text ranks the batch's motions by
    Euclidean distance, and top-k is the fraction of texts whose own motion is among the k
    nearest. Chance level is ``k / batch_size``. Motions at the own motion's distance (within
    ``TIE_TOLERANCE``, relative) share its rank at random: each counts its expected hit.
    """
    text_features, motion_features = _as_array(text_features), _as_array(motion_features)
    if text_features.shape != motion_features.shape:
        raise ValueError(
            f"text and motion features must pair up row by row; got {text_features.shape} and "
            f"{motion_features.shape}."
        )
    count = text_features.shape[0] // batch_size * batch_size
    if count == 0:
        raise ValueError(
            f"R-precision needs at least batch_size={batch_size} pairs, "
            f"got {text_features.shape[0]}."
        )
    order = rng.permutation(text_features.shape[0])[:count].reshape(-1, batch_size)
    hits = np.zeros(top_k)
    for batch in order:
        distances = euclidean_distances(text_features[batch], motion_features[batch])
        own = np.diag(distances)[:, None]
        # Motions as far as the text's own (to float rounding) are tied with it and the tie is
        # broken at random: top-k holds the own motion with probability (k - nearer) / tied.
        # So a row whose motions all look the same scores chance, whatever the rounding.
        tolerance = TIE_TOLERANCE * np.maximum(own, 1.0)
        nearer = np.sum(distances < own - tolerance, axis=1)
        tied = np.sum(np.abs(distances - own) <= tolerance, axis=1)
        hits += [np.clip((k - nearer) / tied, 0.0, 1.0).sum() for k in range(1, top_k + 1)]
    return hits / count


def multimodal_distance(
    text_features: np.ndarray | torch.Tensor, motion_features: np.ndarray | torch.Tensor
) -> float:
    """Return MM-Dist: the mean Euclidean distance of each text to its own motion.

    Both feature sets are ``(n, dim)``, paired by row.
    """
    text_features, motion_features = _as_array(text_features), _as_array(motion_features)
    if text_features.shape != motion_features.shape:
        raise ValueError(f"Shapes differ: {text_features.shape} and {motion_features.shape}.")
    return float(np.linalg.norm(text_features - motion_features, axis=1).mean())


def _distinct_pairs(
    count: int, num_pairs: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    first = rng.integers(count, size=num_pairs)
    second = (first + rng.integers(1, count, size=num_pairs)) % count  # never the same index
    return first, second


def diversity(
    features: np.ndarray | torch.Tensor, rng: np.random.Generator, num_pairs: int = 300
) -> float:
    """Return the mean distance between ``num_pairs`` random pairs of distinct rows of ``features``.

    Guo et al. use 300 pairs on the evaluator's motion features; the bilateral paper 500 pairs on
    its hand-autoencoder features. Pairs are drawn with replacement across pairs, so any set of at
    least two samples works.
    """
    features = _as_array(features)
    _check_matrix(features, "features", minimum=2)
    first, second = _distinct_pairs(features.shape[0], num_pairs, rng)
    return float(np.linalg.norm(features[first] - features[second], axis=1).mean())


def multimodality_pairs(
    conditions: int, samples: int, rng: np.random.Generator, num_pairs: int = 10
) -> np.ndarray:
    """Return the sample pairs MultiModality compares: ``(conditions, num_pairs, 2)`` indices.

    Each condition's ``num_pairs`` pairs are distinct sample indices in ``[0, samples)``. A
    protocol can draw them before generating and generate only the samples they name: at most
    ``2 × num_pairs`` per condition (about 15 of Guo et al.'s 30 for 10 pairs), with the same
    distribution of the metric, because the samples of one condition are independent draws.
    """
    if samples < 2:
        raise ValueError(f"MultiModality needs at least 2 samples per condition, got {samples}.")
    pairs = [np.stack(_distinct_pairs(samples, num_pairs, rng), axis=1) for _ in range(conditions)]
    return np.stack(pairs) if pairs else np.zeros((0, num_pairs, 2), dtype=np.int64)


def multimodality_of_pairs(
    features: list[np.ndarray | torch.Tensor] | np.ndarray | torch.Tensor, pairs: np.ndarray
) -> float:
    """Return the mean distance of ``pairs`` ``(conditions, num_pairs, 2)`` of ``features``.

    ``features[c]`` holds condition ``c``'s samples ``(samples_c, dim)``; ``pairs[c]`` indexes
    into them. The number of samples may differ between conditions.
    """
    pairs = np.asarray(pairs)
    if pairs.ndim != 3 or pairs.shape[2] != 2 or len(features) != pairs.shape[0]:
        raise ValueError(
            f"pairs must be (conditions={len(features)}, num_pairs, 2), got {pairs.shape}."
        )
    distances = [
        np.linalg.norm(condition[index[:, 0]] - condition[index[:, 1]], axis=1)
        for condition, index in zip(map(_as_array, features), pairs, strict=True)
    ]
    return float(np.mean(distances))


def compact_pairs(pairs: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Return the sample slots ``pairs`` ``(conditions, num_pairs, 2)`` read, and the pairs
    re-indexed into them: with ``used, local = compact_pairs(pairs)``, features of only the
    ``used[c]`` samples of each condition give ``multimodality_of_pairs(compact, local)`` equal
    to the value of all samples with ``pairs``."""
    used = [np.unique(condition) for condition in pairs]
    local = [
        np.searchsorted(slots, condition) for slots, condition in zip(used, pairs, strict=True)
    ]
    return used, np.stack(local) if local else np.asarray(pairs)


def multimodality(
    features: np.ndarray | torch.Tensor, rng: np.random.Generator, num_pairs: int = 10
) -> float:
    """Return MultiModality: the mean distance between samples generated for the *same* condition.

    ``features`` is ``(conditions, samples, dim)``: several samples of each condition (Guo et al.:
    100 conditions × 30 samples, 10 pairs). For each condition ``num_pairs`` pairs of distinct
    samples are drawn (``multimodality_pairs``); the result is the mean pair distance over all
    conditions.
    """
    features = _as_array(features)
    if features.ndim != 3 or features.shape[1] < 2:
        raise ValueError(f"features must be (conditions, samples >= 2, dim), got {features.shape}.")
    pairs = multimodality_pairs(features.shape[0], features.shape[1], rng, num_pairs)
    return multimodality_of_pairs(features, pairs)


def _two_sided_t_probability(t: float, df: int) -> float:
    """Return ``P(|T| < t)`` for Student's t with an integer ``df`` (closed form, exact).

    With ``θ = atan(t / √df)``, ``c = cos θ`` and ``s = sin θ`` (Abramowitz & Stegun 26.7.3–4):
    odd ``df``: ``(2/π) (θ + s (c + 2/3 c³ + (2·4)/(3·5) c⁵ + … ))`` up to ``c^(df-2)``;
    even ``df``: ``s (1 + 1/2 c² + (1·3)/(2·4) c⁴ + … )`` up to ``c^(df-2)``.
    """
    theta = math.atan(t / math.sqrt(df))
    cosine, sine = math.cos(theta), math.sin(theta)
    if df % 2 == 1:
        term, total = cosine, 0.0
        for k in range(1, (df - 1) // 2 + 1):
            total += term
            term *= cosine**2 * (2 * k) / (2 * k + 1)
        return 2 / math.pi * (theta + sine * total)
    term, total = 1.0, 0.0
    for k in range(1, df // 2 + 1):
        total += term
        term *= cosine**2 * (2 * k - 1) / (2 * k)
    return sine * total


def t_critical(df: int, confidence: float = 0.95) -> float:
    """Return the two-sided critical value of Student's t with ``df`` degrees of freedom.

    ``P(|T| < t_critical(df)) = confidence``: 12.706 for one degree of freedom, 4.303 for two,
    2.093 for 19, towards 1.960 as ``df`` grows. Found by bisection on the exact distribution
    function, to about 1e-12.
    """
    if int(df) != df or df < 1:
        raise ValueError(f"degrees of freedom must be a positive integer, got {df}.")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}.")
    low, high = 0.0, 1.0
    while _two_sided_t_probability(high, int(df)) < confidence:
        low, high = high, 2 * high
    for _ in range(200):
        middle = (low + high) / 2
        if _two_sided_t_probability(middle, int(df)) < confidence:
            low = middle
        else:
            high = middle
        if high - low < 1e-13 * high:
            break
    return (low + high) / 2


def mean_ci95(values: np.ndarray | list[float]) -> tuple[float, float | None]:
    """Return the mean over replications and the half-width of its 95 % confidence interval.

    The half-width is ``t s / √R``: ``s`` the unbiased standard deviation of the ``R`` values and
    ``t = t_critical(R - 1)`` Student's two-sided 95 % value (4.303 for 3 replications, 2.093 for
    20). It is None for a single replication, and exactly 0 when every replication gave the same
    value (their float mean can differ from it in the last bit, and the spread with it).
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size == 0:
        raise ValueError(f"values must be a non-empty 1-D sequence, got shape {values.shape}.")
    if values.size == 1:
        return float(values[0]), None
    if np.all(values == values[0]):
        return float(values[0]), 0.0
    spread = values.std(ddof=1) / np.sqrt(values.size)
    return float(values.mean()), float(t_critical(values.size - 1) * spread)


def wasserstein_1d(first: np.ndarray | torch.Tensor, second: np.ndarray | torch.Tensor) -> float:
    """Return the 1-D Wasserstein (earth mover's) distance of two samples, in their unit.

    ``W₁ = ∫ |F₁(x) − F₂(x)| dx`` for the empirical distribution functions of the two samples
    (any shapes, flattened; the sizes may differ): exact, from the sorted union of the values.
    """
    first, second = np.sort(_as_array(first).ravel()), np.sort(_as_array(second).ravel())
    if first.size == 0 or second.size == 0:
        raise ValueError(
            f"wasserstein_1d needs two non-empty samples, got {first.size} and {second.size}."
        )
    values = np.sort(np.concatenate((first, second)))
    cdf_first = np.searchsorted(first, values[:-1], side="right") / first.size
    cdf_second = np.searchsorted(second, values[:-1], side="right") / second.size
    return float(np.sum(np.abs(cdf_first - cdf_second) * np.diff(values)))


def window_features(
    frame_features: np.ndarray | torch.Tensor, window: int, stride: int | None = None
) -> np.ndarray:
    """Return the features ``(windows, 2 * dim)`` of a clip's windows of ``window`` frames.

    ``frame_features`` is one clip's ``(frames, dim)``; windows start every ``stride`` frames
    (default ``window // 2``) and each is summarised by the mean and the (population) standard
    deviation of its frames' features, side by side. The mean says which poses the window holds,
    the standard deviation how much they change within it: a hand frozen in a realistic pose has
    realistic means and zero deviation. A clip shorter than ``window`` is one window of all its
    frames.
    """
    features = _as_array(frame_features)
    _check_matrix(features, "frame_features")
    stride = max(1, window // 2) if stride is None else stride
    if window < 1 or stride < 1:
        raise ValueError(f"window and stride must be positive, got {window} and {stride}.")
    if features.shape[0] <= window:
        windows = features[None]
    else:
        starts = np.arange(0, features.shape[0] - window + 1, stride)
        windows = features[starts[:, None] + np.arange(window)]  # (windows, window, dim)
    return np.concatenate((windows.mean(axis=1), windows.std(axis=1)), axis=-1)
