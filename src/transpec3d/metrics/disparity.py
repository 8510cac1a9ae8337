"""Disparity error metrics (Middlebury 2014, KITTI 2015, Booster).

Every metric is computed on the pixels where the ground truth is valid (finite), optionally
restricted further by a region mask (a material class, say). With ``e = |d_pred - d_gt|``
in pixels:

- ``mae`` (Middlebury "avgerr", KITTI/Booster "EPE") and ``rmse``: mean of ``e`` and root
  mean of ``e**2`` over the pixels with a finite error;
- ``bad_<t>`` for t in :data:`BAD_THRESHOLDS`: percentage of scored pixels with ``e > t``;
- ``d1``: KITTI's D1, percentage with ``e > 3`` px **and** ``e > 5 %`` of the true disparity;
- ``a50 a90 a95 a99``: quantiles of ``e`` (the smallest error that at least q % of the
  scored pixels do not exceed, i.e. the inverted CDF, no interpolation);
- ``density``: percentage of valid ground-truth pixels that the method predicted (a
  finite value), measured before any filling.

Missing predictions (NaN / inf) follow one policy of :data:`MISSING_POLICIES`:

``bad`` (default, Middlebury)
    a missing pixel counts as wrong at every threshold: its error is +inf, so it enters
    bad-t, D1 and the quantiles (A95 is inf when more than 5 % are missing) but not MAE
    and RMSE, which are over the predicted pixels only — read them with the density.
``fill`` (KITTI)
    missing pixels are filled by KITTI's background interpolation (:func:`fill_missing`)
    and then scored like the others.
``ignore``
    missing pixels are left out; every metric is over the predicted pixels only.

Pooling: :class:`ErrorStats` holds sums and counts that add up over images, so pooled
("over all pixels") figures are exact, except the pooled quantiles, which come from a
histogram of ``e`` with bins of :data:`HISTOGRAM_BIN` px (the upper edge of the bin is
reported). Per-image quantiles are exact. The bad-t counts are read off the same histogram,
exactly, since every threshold is a bin edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BAD_THRESHOLDS: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
QUANTILES: tuple[int, ...] = (50, 90, 95, 99)
D1_ABSOLUTE_PX = 3.0
D1_RELATIVE = 0.05
MISSING_POLICIES: dict[str, str] = {
    "bad": "missing predictions count as bad (Middlebury)",
    "fill": "missing predictions filled by background interpolation (KITTI)",
    "ignore": "missing predictions ignored",
}
HISTOGRAM_BIN = 1.0 / 64.0
HISTOGRAM_MAX = 1024.0
_N_BINS = int(HISTOGRAM_MAX / HISTOGRAM_BIN)


def metric_names() -> list[str]:
    """Names of the metrics in table order."""
    return (
        ["density", "mae", "rmse"]
        + [bad_name(t) for t in BAD_THRESHOLDS]
        + ["d1"]
        + [f"a{q}" for q in QUANTILES]
    )


def bad_name(threshold: float) -> str:
    """Key of the bad-t metric: ``bad_0.5``, ``bad_2``."""
    return f"bad_{threshold:g}"


def fill_missing(disparity: np.ndarray) -> np.ndarray:
    """Fill missing values by KITTI's background interpolation.

    Along each row a gap between two predicted pixels takes the smaller (farther, i.e.
    background) of the two bounding values, and a gap at either end of a row takes the
    nearest predicted value. Rows with no prediction at all are then filled the same way
    along the columns (the KITTI devkit only extrapolates upward and downward here; filling
    interior rows too gives every pixel a value whenever any pixel was predicted).

    Parameters
    ----------
    disparity : ndarray, shape (H, W)
        Prediction, NaN or inf where missing.

    Returns
    -------
    ndarray, shape (H, W), float64
        Filled copy; all NaN when the input had no finite value.
    """
    values = np.asarray(disparity, dtype=np.float64)
    values = np.where(np.isfinite(values), values, np.nan)
    filled = _fill_rows(values)
    return _fill_rows(filled.T).T


def _fill_rows(values: np.ndarray) -> np.ndarray:
    valid = ~np.isnan(values)
    width = values.shape[1]
    columns = np.broadcast_to(np.arange(width), values.shape)
    previous = np.maximum.accumulate(np.where(valid, columns, -1), axis=1)
    following = np.minimum.accumulate(np.where(valid, columns, width)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(values.shape[0])[:, None]
    left = np.where(previous >= 0, values[rows, np.clip(previous, 0, width - 1)], np.nan)
    right = np.where(following < width, values[rows, np.clip(following, 0, width - 1)], np.nan)
    return np.where(valid, values, np.fmin(left, right))


def downsample_disparity(disparity: np.ndarray, factor: int) -> np.ndarray:
    """Nearest downsampling by an integer factor, values divided by it (as Booster).

    Output pixel (x, y) takes input pixel (factor x, factor y): with pixel centres at
    integer coordinates both grids then share the same origin. Shape ``(ceil(H/f),
    ceil(W/f))``.
    """
    if factor < 1:
        raise ValueError(f"factor must be >= 1, not {factor}")
    values = np.asarray(disparity)
    if factor == 1:
        return values
    return values[::factor, ::factor] / factor


def pixel_errors(gt: np.ndarray, pred: np.ndarray, missing: str = "bad") -> tuple[np.ndarray, np.ndarray]:
    """Absolute disparity error per pixel under a missing-prediction policy.

    Parameters
    ----------
    gt, pred : ndarray, shape (H, W)
        Ground truth and prediction, pixels; NaN or inf where invalid / missing.
    missing : {"bad", "fill", "ignore"}
        See the module docstring.

    Returns
    -------
    errors : ndarray, shape (H, W), float64
        ``|pred - gt|``; NaN where the ground truth is invalid or (``ignore``) the
        prediction is missing; +inf for a missing prediction under ``bad``.
    predicted : ndarray, shape (H, W), bool
        Where the raw prediction is finite.
    """
    gt = np.asarray(gt, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    if gt.shape != pred.shape or gt.ndim != 2:
        raise ValueError(f"prediction shape {pred.shape} differs from ground truth {gt.shape}")
    if missing not in MISSING_POLICIES:
        raise ValueError(f"missing must be one of {sorted(MISSING_POLICIES)}, not {missing!r}")
    predicted = np.isfinite(pred)
    gt_valid = np.isfinite(gt)
    if missing == "fill":
        pred = fill_missing(pred)
    errors = np.abs(pred - np.where(gt_valid, gt, np.nan))
    if missing == "bad":
        errors[gt_valid & ~np.isfinite(pred)] = np.inf
    else:
        errors[~np.isfinite(errors)] = np.nan
    return errors, predicted


@dataclass
class ErrorStats:
    """Sufficient statistics of a set of scored pixels; ``a + b`` pools two sets.

    Attributes
    ----------
    n_gt : int
        Valid ground-truth pixels in the region.
    n_predicted : int
        Of those, the ones with a finite raw prediction.
    n_scored : int
        Pixels that enter bad-t, D1 and the quantiles.
    n_finite : int
        Pixels with a finite error (they enter MAE and RMSE).
    sum_abs, sum_sq : float
        Sums of ``e`` and ``e**2`` over the finite errors.
    n_bad : ndarray, shape (len(BAD_THRESHOLDS),), int64
    n_d1 : int
    histogram : ndarray, shape (HISTOGRAM_MAX / HISTOGRAM_BIN + 1,), int64
        Counts of ``e`` per bin ``(k, k + 1] * HISTOGRAM_BIN`` (bin 0 includes 0); the last
        bin holds ``e > HISTOGRAM_MAX`` and +inf.
    """

    n_gt: int
    n_predicted: int
    n_scored: int
    n_finite: int
    sum_abs: float
    sum_sq: float
    n_bad: np.ndarray
    n_d1: int
    histogram: np.ndarray

    @classmethod
    def empty(cls) -> ErrorStats:
        """Statistics of no pixel (the neutral element of ``+``)."""
        return cls(0, 0, 0, 0, 0.0, 0.0, np.zeros(len(BAD_THRESHOLDS), np.int64), 0,
                   np.zeros(_N_BINS + 1, np.int64))

    @classmethod
    def from_errors(cls, errors: np.ndarray, gt: np.ndarray, predicted: np.ndarray,
                    mask: np.ndarray | None = None) -> ErrorStats:
        """Statistics of one image (or of the pixels of `mask` in it).

        Parameters
        ----------
        errors, predicted : ndarray, shape (H, W) or (N,)
            From :func:`pixel_errors` (any shape, as long as all arrays agree).
        gt : ndarray, same shape
            Ground truth, pixels (needed by D1's relative test).
        mask : ndarray of bool, same shape, optional
            Region to score; all pixels when omitted.
        """
        return cls._from_scored(*_select(errors, gt, predicted, mask))

    @classmethod
    def _from_scored(cls, e: np.ndarray, d_gt: np.ndarray, n_gt: int, n_predicted: int) -> ErrorStats:
        # Right-closed bins ((k-1)/64, k/64], bin 0 holding 0 too: every threshold is a bin
        # edge (a multiple of 1/64), so bad-t counts come exactly from the histogram.
        # Scaling by a power of two is exact; +inf and e > HISTOGRAM_MAX land in the last bin.
        bins = np.clip(np.ceil(e * (1 / HISTOGRAM_BIN)) - 1, 0, _N_BINS).astype(np.intp)
        histogram = np.bincount(bins, minlength=_N_BINS + 1)
        at_most = np.cumsum(histogram)
        n_bad = np.array([e.size - at_most[_threshold_bin(t)] for t in BAD_THRESHOLDS], np.int64)
        large = e > D1_ABSOLUTE_PX
        n_d1 = int(np.count_nonzero(e[large] > D1_RELATIVE * np.abs(d_gt[large])))
        e_finite = e if histogram[_N_BINS] == 0 else e[np.isfinite(e)]
        return cls(n_gt=n_gt, n_predicted=n_predicted, n_scored=int(e.size), n_finite=int(e_finite.size),
                   sum_abs=float(e_finite.sum()), sum_sq=float(np.dot(e_finite, e_finite)),
                   n_bad=n_bad, n_d1=n_d1, histogram=histogram)

    def __add__(self, other: ErrorStats) -> ErrorStats:
        return ErrorStats(
            self.n_gt + other.n_gt,
            self.n_predicted + other.n_predicted,
            self.n_scored + other.n_scored,
            self.n_finite + other.n_finite,
            self.sum_abs + other.sum_abs,
            self.sum_sq + other.sum_sq,
            self.n_bad + other.n_bad,
            self.n_d1 + other.n_d1,
            self.histogram + other.histogram,
        )

    def metrics(self) -> dict[str, float]:
        """Metrics of these pixels (percentages for density, bad-t and D1; px otherwise).

        Quantiles come from the histogram (upper bin edge, inf for the overflow bin).
        Every value is NaN when no pixel was scored.
        """
        out = {"n_pixels": self.n_gt}
        out["density"] = _percent(self.n_predicted, self.n_gt)
        out["mae"] = self.sum_abs / self.n_finite if self.n_finite else math.nan
        out["rmse"] = math.sqrt(self.sum_sq / self.n_finite) if self.n_finite else math.nan
        for t, n in zip(BAD_THRESHOLDS, self.n_bad):
            out[bad_name(t)] = _percent(int(n), self.n_scored)
        out["d1"] = _percent(self.n_d1, self.n_scored)
        cumulative = np.cumsum(self.histogram)
        for q in QUANTILES:
            if self.n_scored == 0:
                out[f"a{q}"] = math.nan
                continue
            rank = max(1, math.ceil(q / 100 * self.n_scored))
            b = int(np.searchsorted(cumulative, rank))
            out[f"a{q}"] = math.inf if b >= _N_BINS else (b + 1) * HISTOGRAM_BIN
        return out


def exact_quantiles(errors: np.ndarray) -> dict[str, float]:
    """Quantiles A50..A99 of a 1-D array of errors (inverted CDF; may be inf)."""
    if errors.size == 0:
        return {f"a{q}": math.nan for q in QUANTILES}
    ranks = [max(1, math.ceil(q / 100 * errors.size)) - 1 for q in QUANTILES]
    ordered = np.partition(errors, ranks)
    return {f"a{q}": float(ordered[rank]) for q, rank in zip(QUANTILES, ranks)}


def region_scores(errors: np.ndarray, gt: np.ndarray, predicted: np.ndarray,
                  mask: np.ndarray | None = None) -> tuple[ErrorStats, dict[str, float]]:
    """Statistics for pooling and the exact metrics of one image region.

    Arguments as :meth:`ErrorStats.from_errors`.

    Returns
    -------
    stats : ErrorStats
    metrics : dict
        :meth:`ErrorStats.metrics` with exact quantiles.
    """
    e, d_gt, n_gt, n_predicted = _select(errors, gt, predicted, mask)
    stats = ErrorStats._from_scored(e, d_gt, n_gt, n_predicted)
    metrics = stats.metrics()
    metrics.update(exact_quantiles(e))
    return stats, metrics


def _select(errors, gt, predicted, mask):
    """Scored errors and their ground truth in a region, with the region's counts."""
    region = np.isfinite(gt)
    if mask is not None:
        region &= mask
    e = errors[region]
    scored = ~np.isnan(e)
    return e[scored], gt[region][scored], int(np.count_nonzero(region)), int(np.count_nonzero(predicted[region]))


def score_disparity(gt: np.ndarray, pred: np.ndarray, missing: str = "bad",
                    mask: np.ndarray | None = None) -> dict[str, float]:
    """All metrics of one prediction against its ground truth (exact quantiles).

    Parameters
    ----------
    gt, pred : ndarray, shape (H, W)
        Disparity in pixels, NaN or inf where invalid / missing.
    missing : {"bad", "fill", "ignore"}
    mask : ndarray of bool, shape (H, W), optional
        Score only these pixels (in addition to the valid ground truth).

    Returns
    -------
    dict
        ``n_pixels`` and the metrics of :func:`metric_names`.
    """
    errors, predicted = pixel_errors(gt, pred, missing)
    return region_scores(errors, np.asarray(gt, dtype=np.float64), predicted, mask)[1]


def mean_over_images(per_image: list[dict[str, float]]) -> dict[str, float]:
    """Average each metric over the images that scored at least one pixel.

    ``n_pixels`` is summed; ``n_images`` counts the images averaged.
    """
    used = [m for m in per_image if m["n_pixels"] > 0 and not math.isnan(m["bad_2"])]
    out: dict[str, float] = {"n_pixels": sum(m["n_pixels"] for m in used), "n_images": len(used)}
    for name in metric_names():
        values = [m[name] for m in used if not math.isnan(m[name])]
        out[name] = float(np.mean(values)) if values else math.nan
    return out


def _threshold_bin(threshold: float) -> int:
    """Last histogram bin whose values are all <= `threshold` (a multiple of the bin width)."""
    edge = threshold / HISTOGRAM_BIN
    if not edge.is_integer():
        raise ValueError(f"threshold {threshold} is not a multiple of {HISTOGRAM_BIN}")
    return int(edge) - 1


def _percent(count: int, total: int) -> float:
    return 100.0 * count / total if total else math.nan
