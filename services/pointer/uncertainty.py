"""How uncertain a pointed point is: its 2x2 covariance on the table (workplane x, y, m^2).

Four parts (issue 13):
- keypoint pixel noise: sigma_px per joint at score 1, growing as 1 / score;
- depth noise at the joint's range: the D415's RMS depth error sigma_z = z^2 * subpixel /
  (fx * baseline), and the uncertainty of each joint centre's push back behind the surface;
- both propagated through deprojection, the chosen ray and the plane intersection with a
  Jacobian (central differences over each used joint's u, v, depth and push back): one frame's
  covariance, which the window's n hits average (/ n);
- the measured spread of the raw hits the smoothing window holds (sample covariance / n);
- then the pointing model's systematic error prior, `bias_sigma_m`^2 I, which does not average.

The frame part and the window spread overlap (both see the random frame-to-frame noise); they
are summed, which errs on the wide side when the noise model is right, and the spread still
catches what it leaves out (tremor, a drifting hand). Pure numpy: no settings, no I/O.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.geometry import Intrinsics, Plane, WorkplaneFrame, deproject
from services.geometry.workplane import camera_to_workplane
from services.pointer.locate import Observation, behind_surface
from services.pointer.rays import (
    FINGERTIP_ORIGIN,
    FULL_BEND_DEG,
    LINES,
    NEEDS,
    fingertip,
    sight_origin,
)

FloatArray = NDArray[np.float64]

#: Below this score a keypoint's sigma stops growing (a 0 score would make it infinite).
SCORE_FLOOR = 0.05
#: Central-difference step as a share of each parameter's sigma: small enough to be the
#: Jacobian, large enough to be far above rounding (0.1 sigma of 3 px is 0.3 px).
STEP_OF_SIGMA = 0.1
#: The four parameters of each used joint, in this order.
PARAMS = ("u", "v", "z", "behind")
#: Models too far from linear at real noise for the Jacobian alone: `blend`'s weight follows the
#: elbow bend, an angle that folds at a straight arm and is capped at full bend. Measured
#: against Monte Carlo, its Jacobian covariance is 1.2-1.8x too small at bends of 7-24 deg.
#: These get a nonlinear correction from fixed draws (see `hit_covariance`).
SAMPLED_MODELS = frozenset({"blend"})
#: The fixed draws (antithetic pairs: odd moments cancel): the same every frame, so a point's
#: covariance is a deterministic function of its observations.
DRAWS = np.random.default_rng(20261217).standard_normal((256, 4 * 3))
DRAWS = np.vstack([DRAWS, -DRAWS])


@dataclass(frozen=True, slots=True)
class NoiseModel:
    """The noise each measured quantity carries (see the module docstring)."""

    keypoint_sigma_px: Mapping[str, float]
    depth_subpixel: float = 0.08
    baseline_m: float = 0.055
    joint_depth_sigma_m: float = 0.01

    @classmethod
    def zero(cls) -> NoiseModel:
        return cls({}, 0.0, 0.055, 0.0)


def depth_sigma_m(z: float, fx: float, subpixel: float, baseline_m: float) -> float:
    """RMS depth error of a stereo camera at range z (m): z^2 * subpixel / (fx * baseline)."""
    return z * z * subpixel / (fx * baseline_m)


def keypoint_sigma_px(sigma_px: float, score: float) -> float:
    """A keypoint's pixel sigma at its score: `sigma_px` at score 1, growing as 1 / score."""
    return sigma_px / max(score, SCORE_FLOOR)


@dataclass(frozen=True, slots=True)
class Parameters:
    """The measured quantities one ray's point is a function of: `names` ("wrist.u", ...),
    their values and their sigmas, each joint's four in PARAMS order."""

    joints: tuple[str, ...]
    names: tuple[str, ...]
    values: FloatArray
    sigmas: FloatArray


def parameters(
    model: str,
    observed: Mapping[str, Observation],
    joint_depth_m: Mapping[str, float],
    noise: NoiseModel,
    fx: float,
) -> Parameters | None:
    """The parameters of `model`'s ray for these observations; None when a joint is missing."""
    joints = NEEDS[model]
    if any(j not in observed for j in joints):
        return None
    values, sigmas, names = [], [], []
    for j in joints:
        o = observed[j]
        s_px = keypoint_sigma_px(noise.keypoint_sigma_px.get(j, 0.0), o.score)
        values += [o.u, o.v, o.z, joint_depth_m.get(j, 0.0)]
        sigmas += [
            s_px,
            s_px,
            depth_sigma_m(o.z, fx, noise.depth_subpixel, noise.baseline_m),
            noise.joint_depth_sigma_m,
        ]
        names += [f"{j}.{p}" for p in PARAMS]
    return Parameters(tuple(joints), tuple(names), np.array(values), np.array(sigmas))


def hits_xy(
    model: str,
    joints: Sequence[str],
    values: FloatArray,
    intr: Intrinsics,
    plane: Plane,
    frame: WorkplaneFrame,
    full_bend_deg: float = FULL_BEND_DEG,
) -> FloatArray:
    """The table point (workplane x, y) of `model`'s ray for each row of parameter values
    ((N, 4 * len(joints)), Parameters order): (N, 2), NaN where the ray misses the plane."""
    vals = np.atleast_2d(np.asarray(values, dtype=np.float64))
    n = vals.shape[0]
    points: dict[str, FloatArray] = {}
    for k, j in enumerate(joints):
        u, v, z, behind = (vals[:, 4 * k + i] for i in range(4))
        surface = deproject(intr, np.column_stack([u, v]), z)
        points[j] = behind_surface(surface, behind)
    origins, throughs = rays_batch(model, points, full_bend_deg)
    # intersect_ray_plane's test (t > 0, not parallel), without its per-ray reasons: N is large.
    u = throughs - origins
    with np.errstate(invalid="ignore", divide="ignore"):
        denom = u @ plane.normal
        t = -(origins @ plane.normal + plane.d) / denom
        ok = (np.abs(denom) > 1e-6 * np.linalg.norm(u, axis=1)) & (t > 0.0) & np.isfinite(t)
    xy: FloatArray = np.full((n, 2), np.nan)
    if ok.any():
        hit = origins[ok] + t[ok, None] * u[ok]
        xy[ok] = camera_to_workplane(frame, hit)[:, :2]
    return xy


def rays_batch(
    model: str, points: Mapping[str, FloatArray], full_bend_deg: float = FULL_BEND_DEG
) -> tuple[FloatArray, FloatArray]:
    """`make_ray` over (N, 3) arrays of joints at once: (origins, throughs), (N, 3) each.
    The same arithmetic as services/pointer/rays.py, vectorised (a test holds them equal)."""
    if model in LINES:
        o, t = LINES[model]
        return points[o], points[t]
    if model in FINGERTIP_ORIGIN:
        return points[FINGERTIP_ORIGIN[model]], fingertip(points["elbow"], points["wrist"])
    if model == "sight_fingertip":
        return sight_origin(points["shoulder"], points["eyes"]), points["fingertip"]
    s, e, w = points["shoulder"], points["elbow"], points["wrist"]
    upper, fore = e - s, w - e
    nu = np.linalg.norm(upper, axis=1)
    nf = np.linalg.norm(fore, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.einsum("ij,ij->i", upper, fore) / (nu * nf)
        bend = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
        k = np.where((nu < 1e-6) | (nf < 1e-6), 0.0, np.clip(bend / full_bend_deg, 0.0, 1.0))
        ls, lf = np.linalg.norm(w - s, axis=1), np.linalg.norm(w - e, axis=1)
        d = (1.0 - k)[:, None] * (w - s) / ls[:, None] + k[:, None] * (w - e) / lf[:, None]
        nd = np.linalg.norm(d, axis=1)
        origin = w - d / nd[:, None]
    plain = (ls < 1e-9) | (lf < 1e-9) | ~(nd >= 1e-9)
    origin[plain] = s[plain]
    return origin, w


def hit_covariance(
    model: str,
    observed: Mapping[str, Observation],
    intr: Intrinsics,
    plane: Plane,
    frame: WorkplaneFrame,
    joint_depth_m: Mapping[str, float],
    noise: NoiseModel,
    full_bend_deg: float = FULL_BEND_DEG,
) -> FloatArray | None:
    """One frame's table covariance (2, 2) from keypoint and depth noise, J diag(sigma^2) J^T;
    None when a joint is missing or a nudged ray leaves the plane (no linear estimate there)."""
    par = parameters(model, observed, joint_depth_m, noise, intr.fx)
    if par is None:
        return None
    active = np.flatnonzero(par.sigmas > 0.0)
    if active.size == 0:
        return np.zeros((2, 2))
    steps = STEP_OF_SIGMA * par.sigmas[active]
    rows = np.repeat(par.values[None, :], 2 * active.size, axis=0)
    idx = np.arange(active.size)
    rows[2 * idx, active] += steps
    rows[2 * idx + 1, active] -= steps
    xy = hits_xy(model, par.joints, rows, intr, plane, frame, full_bend_deg)
    if not np.all(np.isfinite(xy)):
        return None
    jac = (xy[0::2] - xy[1::2]).T / (2.0 * steps)  # (2, active)
    cov = (jac * par.sigmas[active] ** 2) @ jac.T
    if model in SAMPLED_MODELS:
        cov = cov + _nonlinear_part(model, par, jac, active, intr, plane, frame, full_bend_deg)
    return psd(cov)


def _nonlinear_part(
    model: str,
    par: Parameters,
    jac: FloatArray,
    active: NDArray[np.intp],
    intr: Intrinsics,
    plane: Plane,
    frame: WorkplaneFrame,
    full_bend_deg: float,
) -> FloatArray:
    """What the linearisation misses, from the fixed draws with the linear map as a control
    variate: cov(f(x + d)) - cov(J d) over the same draws. The two share their sampling noise
    wherever f is near linear, so 512 draws measure the difference well."""
    delta = DRAWS[:, : par.values.size] * par.sigmas
    xy = hits_xy(model, par.joints, par.values + delta, intr, plane, frame, full_bend_deg)
    ok = np.all(np.isfinite(xy), axis=1)
    if ok.sum() < len(xy) // 2:
        return np.zeros((2, 2))
    lin = delta[ok][:, active] @ jac.T
    diff: FloatArray = np.cov(xy[ok], rowvar=False) - np.cov(lin, rowvar=False)
    return diff


def window_covariance(hits_xy: FloatArray) -> FloatArray:
    """The measured spread of the window's n raw hits, as the covariance of their mean:
    sample covariance / n (zero for fewer than two hits)."""
    pts = np.asarray(hits_xy, dtype=np.float64).reshape(-1, 2)
    n = pts.shape[0]
    if n < 2:
        return np.zeros((2, 2))
    spread: FloatArray = np.cov(pts, rowvar=False, ddof=1) / n
    return psd(spread)


def total_covariance(
    frame_cov: FloatArray | None, window_hits_xy: FloatArray, bias_sigma_m: float
) -> FloatArray:
    """Noise part (one frame's covariance over the window's n hits, plus the window's spread
    over n) + bias_sigma_m^2 I."""
    pts = np.asarray(window_hits_xy, dtype=np.float64).reshape(-1, 2)
    n = max(pts.shape[0], 1)
    noise = window_covariance(pts)
    if frame_cov is not None:
        noise = noise + np.asarray(frame_cov, dtype=np.float64) / n
    return psd(noise + bias_sigma_m**2 * np.eye(2))


def psd(cov: FloatArray) -> FloatArray:
    """The symmetric positive semi-definite matrix nearest `cov` (rounding only, in practice)."""
    sym = 0.5 * (np.asarray(cov, dtype=np.float64) + np.asarray(cov, dtype=np.float64).T)
    w, vec = np.linalg.eigh(sym)
    out: FloatArray = (vec * np.clip(w, 0.0, None)) @ vec.T
    out = 0.5 * (out + out.T)
    # Keep the off-diagonal inside the diagonal's bound exactly (the schema checks xy^2 <= xx yy).
    bound = float(np.sqrt(max(out[0, 0], 0.0) * max(out[1, 1], 0.0)))
    out[0, 1] = out[1, 0] = float(np.clip(out[0, 1], -bound, bound))
    out[0, 0], out[1, 1] = max(out[0, 0], 0.0), max(out[1, 1], 0.0)
    return out


def mahalanobis2(error_xy: FloatArray, cov: FloatArray) -> float:
    """e^T cov^-1 e: below 5.991 inside the 95 % ellipse of a 2D Gaussian (inf if singular)."""
    e = np.asarray(error_xy, dtype=np.float64).reshape(2)
    try:
        return float(e @ np.linalg.solve(np.asarray(cov, dtype=np.float64), e))
    except np.linalg.LinAlgError:
        return float("inf")
