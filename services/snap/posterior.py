"""The probabilistic snap (`snap.decision = "posterior"`): pure numpy, no I/O.

One hand's contiguous recent points give a *still run*: grown back from the newest point, one
point at a time, for as long as every point of the run stays within `still_radius_m` (Euclidean,
table plane) of the run's mean; it stops at the first point that would break that. A plain radius
rather than a Mahalanobis test, because the per-point covariances include a pointing-model prior
that says nothing about whether the hand moves, and the radius is what an operator can reason
about. The run's mean x̄ has covariance

    S = b² I + mean(Σᵢ - bᵢ² I) / n

where Σᵢ is a point's `covariance` and bᵢ its `bias_sigma_m`: the systematic part b does not
average away over frames, the rest does. When the run's points carry no covariance, S = b_f² I +
C/n with b_f the fallback bias sigma and C the run's empirical covariance (its measured spread as
the noise floor).

Pick: the posterior over objects is ∝ N(x̄; μ_c, S + σ_obj² I) (σ_obj: the detector's noise),
uniform prior. Place: the mass of N(x̄, S) inside each area polygon, by a fixed equal-mass point
set (rings at equal-mass radii of the 2D standard normal, equally spaced angles), normalised over
the areas; the same inputs always give the same numbers. When no mass falls in any area (x̄ far
outside them all) each area counts as a blob of its own size: ∝ N(x̄; centre, S + r² I). A place
passes the threshold on the area's own mass, not the normalised one: the probability that the
point lies in it, so a hand still homing in from outside waits (`Weighed`).

The sequential decision (`judge`) runs on every new point: it decides once the run has
`min_samples` and the best posterior reaches `threshold` ("posterior"), else, when the hand has
been still for `deadline_s`, takes the best candidate ("deadline"). Two candidates at or above
`ambiguity_floor` are ambiguous.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from services.snap.base import PointSample

F = npt.NDArray[np.float64]
XY = tuple[float, float]

#: Rings and angles of the place quadrature (RINGS * ANGLES equal-mass points).
RINGS = 32
ANGLES = 32
#: Added to a covariance's diagonal before it is factored (m²): a point-like S stays usable.
JITTER_M2 = 1e-12


@dataclass(frozen=True)
class StillRun:
    """The newest still points of one hand and what their mean is worth."""

    n: int
    mean: XY
    cov: F  # 2x2 covariance of the mean, m²
    spread_m: float  # largest distance of a run point from the mean
    first_stamp: float
    newest_stamp: float
    carried: bool  # the points carried their own covariance

    @property
    def duration_s(self) -> float:
        return self.newest_stamp - self.first_stamp


def run_length(xy: F, radius_m: float) -> tuple[int, float]:
    """Length of the still run ending at the last row of `xy` (oldest first), and its spread."""
    rev = xy[::-1]
    n = len(rev)
    if n == 0:
        return 0, 0.0
    means = np.cumsum(rev, axis=0) / np.arange(1, n + 1)[:, None]
    # dist[k, i]: point i from the mean of the first k+1 (newest) points; only i <= k counts.
    dist = np.linalg.norm(rev[None, :, :] - means[:, None, :], axis=2)
    dist[np.triu_indices(n, 1)] = 0.0
    spread = dist.max(axis=1)
    bad = np.nonzero(spread > radius_m)[0]
    k = int(bad[0]) if len(bad) else n
    if k == 0:
        k = 1  # one point is always still
    return k, float(spread[k - 1])


def still_run(
    samples: Sequence[PointSample], radius_m: float, fallback_bias_sigma_m: float
) -> StillRun | None:
    """The still run at the end of `samples` (oldest first, contiguous); None when empty."""
    if not samples:
        return None
    xy = np.array([(s.x, s.y) for s in samples], dtype=np.float64)
    k, spread = run_length(xy, radius_m)
    run = samples[-k:]
    pts = xy[-k:]
    mean = pts.mean(axis=0)
    return StillRun(
        n=k,
        mean=(float(mean[0]), float(mean[1])),
        cov=mean_covariance(run, pts, fallback_bias_sigma_m),
        spread_m=spread,
        first_stamp=run[0].stamp,
        newest_stamp=run[-1].stamp,
        carried=all(s.cov is not None for s in run),
    )


def _psd(m: F) -> F:
    """The nearest positive semi-definite matrix (negative eigenvalues clipped to 0)."""
    w, v = np.linalg.eigh((m + m.T) / 2.0)
    out: F = (v * np.clip(w, 0.0, None)) @ v.T
    return out


def mean_covariance(run: Sequence[PointSample], pts: F, fallback_bias_sigma_m: float) -> F:
    """S, the covariance of the run's mean (see the module docstring)."""
    n = len(run)
    eye = np.eye(2)
    if all(s.cov is not None for s in run):
        noise = np.zeros((2, 2))
        bias2 = 0.0
        for s in run:
            assert s.cov is not None
            xx, xy, yy = s.cov
            b = s.bias_sigma_m if s.bias_sigma_m is not None else 0.0
            noise += _psd(np.array([[xx, xy], [xy, yy]]) - b * b * eye)
            bias2 += b * b if s.bias_sigma_m is not None else fallback_bias_sigma_m**2
        out: F = (bias2 / n) * eye + noise / (n * n)
        return out
    emp = np.cov(pts.T, ddof=1) if n >= 2 else np.zeros((2, 2))
    fb: F = fallback_bias_sigma_m**2 * eye + np.asarray(emp, dtype=np.float64) / n
    return fb


def _softmax(logits: F) -> F:
    z = np.exp(logits - logits.max())
    out: F = z / z.sum()
    return out


def pick_posterior(mean: XY, cov: F, objects: F, object_sigma_m: float) -> F:
    """P(object | x̄) for objects (m x 2), uniform prior: ∝ N(x̄; μ, S + σ_obj² I)."""
    c = cov + (object_sigma_m**2 + JITTER_M2) * np.eye(2)
    d = objects - np.asarray(mean)
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(c), d)
    return _softmax(-0.5 * m2)


def _quadrature() -> F:
    """Equal-mass points of the 2D standard normal: ring k at the radius holding mass
    (k + 1/2)/RINGS (r = sqrt(-2 ln(1 - q)), closed form), ANGLES equally spaced angles, each
    ring turned by the golden angle so no two rings line up."""
    q = (np.arange(RINGS) + 0.5) / RINGS
    r = np.sqrt(-2.0 * np.log1p(-q))
    golden = math.pi * (3.0 - math.sqrt(5.0))
    theta = 2.0 * math.pi * (np.arange(ANGLES) + 0.5) / ANGLES
    ang = theta[None, :] + golden * np.arange(RINGS)[:, None]
    pts = np.stack([r[:, None] * np.cos(ang), r[:, None] * np.sin(ang)], axis=2)
    out: F = pts.reshape(-1, 2)
    return out


#: The fixed point set (computed once, the same for every call).
QUADRATURE = _quadrature()


def inside(polygon: Sequence[XY], pts: F) -> npt.NDArray[np.bool_]:
    """Even-odd test of many points at once (the rule of `areas.contains`)."""
    x, y = pts[:, 0], pts[:, 1]
    out = np.zeros(len(pts), dtype=bool)
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        if y0 == y1:
            continue
        crosses = (y0 > y) != (y1 > y)
        at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        out ^= crosses & (x < at)
    return out


def area_masses(mean: XY, cov: F, polygons: Sequence[Sequence[XY]]) -> F:
    """Mass of N(x̄, S) inside each polygon (each in [0, 1]; overlaps count for both)."""
    chol = np.linalg.cholesky(cov + JITTER_M2 * np.eye(2))
    pts = np.asarray(mean) + QUADRATURE @ chol.T
    return np.array([inside(p, pts).mean() for p in polygons], dtype=np.float64)


@dataclass(frozen=True)
class Weighed:
    """Candidates weighed for one run: `probs` the posterior (sums to 1), `sure` what the
    threshold is tested on. Pick: the posterior itself. Place: each area's own mass, so a mean
    outside every area (the hand still homing in) does not pass on normalisation alone."""

    probs: F
    sure: F


def place_posterior(
    mean: XY, cov: F, polygons: Sequence[Sequence[XY]], centres: Sequence[XY]
) -> Weighed:
    """P(area | x̄): the masses normalised over the areas; blobs when no mass falls in any.
    `sure` is each area's mass itself (the rest lies outside every area)."""
    masses = area_masses(mean, cov, polygons)
    total = float(masses.sum())
    if total > 0.0:
        return Weighed(masses / total, masses)
    return Weighed(_blobs(mean, cov, polygons, centres), masses)


def _blobs(mean: XY, cov: F, polygons: Sequence[Sequence[XY]], centres: Sequence[XY]) -> F:
    """Each area as a blob of its own size: ∝ N(x̄; centre, S + r² I), r its RMS corner radius."""
    c = np.asarray(centres, dtype=np.float64)
    m2 = np.empty(len(polygons))
    for i, (poly, centre) in enumerate(zip(polygons, c, strict=True)):
        r2 = float(np.mean(np.sum((np.asarray(poly) - centre) ** 2, axis=1)))
        cc = cov + (r2 + JITTER_M2) * np.eye(2)
        d = centre - np.asarray(mean)
        m2[i] = d @ np.linalg.inv(cc) @ d + math.log(np.linalg.det(cc))
    return _softmax(-0.5 * m2)


Kind = Literal["posterior", "deadline"]


@dataclass(frozen=True)
class Judgement:
    """The sequential test on one run: `kind` None means keep waiting."""

    kind: Kind | None
    order: list[int]  # candidate indices, most probable first (ties by index)
    probs: F
    sure: F
    ambiguous: bool

    @property
    def best(self) -> float:
        """The best candidate's value for the threshold (`Weighed.sure`)."""
        return float(self.sure[self.order[0]])


def judge(
    run: StillRun,
    weighed: Weighed,
    *,
    threshold: float,
    ambiguity_floor: float,
    min_samples: int,
    deadline_s: float,
) -> Judgement:
    """Decide now ("posterior"), at the deadline ("deadline"), or not yet (None). Ranking and
    ambiguity use the posterior, the threshold `weighed.sure`."""
    probs = weighed.probs
    order = sorted(range(len(probs)), key=lambda i: (-float(probs[i]), i))
    ambiguous = len(order) >= 2 and float(probs[order[1]]) >= ambiguity_floor
    kind: Kind | None = None
    if run.n >= min_samples:
        if float(weighed.sure[order[0]]) >= threshold:
            kind = "posterior"
        elif run.duration_s >= deadline_s:
            kind = "deadline"
    return Judgement(kind, order, probs, weighed.sure, ambiguous)
