"""A per-hand table correction learned online from confirmed selections, bounded and forgetting.

Each confirmation (a grasp that succeeded, an operator's "yes", an evaluation's truth) gives a
pair: where the pointer said the hand pointed and where the object really is, both x, y on the
table (workplane metres). The pairs fit `[x', y'] = L @ [x, y] + b`, the same kind of map as the
file correction (correction.py), by exponentially weighted least squares: every new pair scales
the older ones' weight by the forgetting factor, so a drifting operator (tiring, changing
stance) is followed. Until `min_affine_pairs` pairs since the last reset the map is a shift
only; after, the linear part is ridged toward the identity as in `fit_hand`.

A map of the whole table cannot follow a miss that changes from place to place (a pose model
that places the wrist worse when the arm crosses the body, say), and a few such places pull the
affine fit off everywhere else. With `local_bandwidth_m` > 0 a local term adds, at each point,
the kernel-weighted mean of the confirmed pairs' residuals after the affine map (Gaussian in
the measured point, bandwidth h), shrunk toward zero by `local_prior` pseudo-pairs of no
residual and capped at `max_local_m`: a place confirmed often is corrected by its own misses, a
place never confirmed by the affine map alone. The recent pairs are kept for it (their weight
forgets as the sums' does; a pair whose weight falls below `MIN_PAIR_WEIGHT` is dropped).

Bounds keep one wrong confirmation (a grasp of the wrong bolt) from wrecking the pointer: the
linear part's stretch and turn are clipped (polar decomposition: a rotation times a symmetric
stretch whose eigenvalues are clipped to 1 +- max_scale), and the shift at the centre of the
confirmed points is capped at max_offset_m.

Frames: the pointer applies the file map first and this map after it, so pairs are kept in
this map's input coordinates (the file-corrected point, or the measured one without a file).
A confirmation's gesture point is what the pointer published, this map already applied: the
map in force is inverted to get the input back. For the affine map alone that is exact when one
map was in force over the whole window (an affine map commutes with the window's mean), which
holds unless another confirmation arrived while the window was being pointed; the local term
varies little over a window's spread, so with it the inverse (by fixed-point iteration) is
close.

Pure: numpy in, numpy out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from services.pointer.correction import HandCorrection

FloatArray = NDArray[np.float64]

#: A pair farther than this from the workplane origin is on no table (workplane metres); the
#: bound also keeps the weighted sums of squares finite (1e300 m squared is infinite).
MAX_COORD_M = 10.0
#: A kept pair whose forgetting weight falls below this no longer counts for the local term.
MIN_PAIR_WEIGHT = 1e-3
#: At most this many recent pairs per hand (with forgetting 1 none would ever fall away).
MAX_PAIRS = 256
#: The inverse of a map with a local term: fixed-point iterations, and when it has converged.
INVERT_ITERATIONS = 50
INVERT_TOLERANCE_M = 1e-6


@dataclass(frozen=True)
class OnlineParams:
    """The learning and its bounds (`[pointer.online_correction]`)."""

    forgetting: float = 0.95
    ridge_m2: float = 1e-3
    min_affine_pairs: int = 6
    max_offset_m: float = 0.10
    max_scale: float = 0.15
    max_rotation_deg: float = 10.0
    local_bandwidth_m: float = 0.03
    local_prior: float = 0.25
    max_local_m: float = 0.10

    def __post_init__(self) -> None:
        if not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f"forgetting {self.forgetting}: give a factor in (0, 1]")
        if self.min_affine_pairs < 3:
            raise ValueError(f"min_affine_pairs {self.min_affine_pairs}: an affine map needs 3")
        if self.ridge_m2 < 0 or self.max_offset_m <= 0:
            raise ValueError("ridge_m2 must be >= 0 and max_offset_m > 0")
        if not 0.0 <= self.max_scale < 1.0 or not 0.0 <= self.max_rotation_deg <= 45.0:
            raise ValueError("max_scale must be in [0, 1) and max_rotation_deg in [0, 45]")
        if self.local_bandwidth_m < 0 or self.local_prior <= 0 or self.max_local_m <= 0:
            raise ValueError(
                "local_bandwidth_m must be >= 0 (0: no local term), local_prior and max_local_m > 0"
            )


def bound_linear(linear: ArrayLike, max_scale: float, max_rotation_deg: float) -> FloatArray:
    """The nearest map within the bounds: `L = R(theta) @ S` (polar decomposition), theta
    clipped to +-max_rotation_deg, S's eigenvalues to [1 - max_scale, 1 + max_scale]. A
    reflection (det < 0) is no correction of pointing: the identity instead."""
    m = np.asarray(linear, dtype=np.float64).reshape(2, 2)
    if not np.all(np.isfinite(m)) or np.linalg.det(m) <= 0:
        return np.eye(2)
    u, sv, vt = np.linalg.svd(m)
    rot = u @ vt
    theta = math.atan2(rot[1, 0], rot[0, 0])
    limit = math.radians(max_rotation_deg)
    theta = min(max(theta, -limit), limit)
    c, s = math.cos(theta), math.sin(theta)
    stretch = vt.T @ np.diag(np.clip(sv, 1.0 - max_scale, 1.0 + max_scale)) @ vt
    out: FloatArray = np.array([[c, -s], [s, c]]) @ stretch
    return out


@dataclass
class HandOnline:
    """One hand's weighted sums of pairs since its last reset, and the map they give."""

    params: OnlineParams
    pairs: int = 0
    _w: float = 0.0
    _sg: FloatArray = field(default_factory=lambda: np.zeros(2))
    _st: FloatArray = field(default_factory=lambda: np.zeros(2))
    _sgg: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    _sgt: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    _map: HandCorrection = field(default_factory=HandCorrection.identity)
    #: The kept pairs (measured, true, weight) and, for the local term, their residuals after
    #: the map in force.
    _kept: list[tuple[FloatArray, FloatArray, float]] = field(default_factory=list)
    _at: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    _residual: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    _weight: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def map(self) -> HandCorrection:
        """The affine part (the whole map without a local term)."""
        return self._map

    def local(self, xy: ArrayLike) -> FloatArray:
        """The local term at each input point (n x 2, metres); zeros without one."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        h = self.params.local_bandwidth_m
        if h <= 0 or len(self._weight) == 0:
            return np.zeros_like(p)
        d2 = ((p[:, None, :] - self._at[None, :, :]) ** 2).sum(axis=2)
        k = self._weight[None, :] * np.exp(-d2 / (2.0 * h * h))
        out: FloatArray = (k @ self._residual) / (self.params.local_prior + k.sum(axis=1))[:, None]
        norm = np.linalg.norm(out, axis=1)
        cap = self.params.max_local_m
        over = norm > cap
        out[over] *= (cap / norm[over])[:, None]
        return out

    def apply(self, xy: ArrayLike) -> FloatArray:
        """The whole map: affine, then the local term (at the input point)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out: FloatArray = self._map.apply(p) + self.local(p)
        return out

    def invert(self, xy: ArrayLike) -> FloatArray:
        """The input points the whole map sends to `xy`: the affine inverse, then fixed-point
        iteration on the local term (it changes little over a bandwidth)."""
        y = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x = invert(self._map, y)
        if self.params.local_bandwidth_m <= 0 or len(self._weight) == 0:
            return x
        for _ in range(INVERT_ITERATIONS):
            nxt = invert(self._map, y - self.local(x))
            moved = float(np.abs(nxt - x).max())
            x = nxt
            if moved < INVERT_TOLERANCE_M:
                break
        return x

    def reset(self) -> None:
        self.pairs = 0
        self._w = 0.0
        self._sg = np.zeros(2)
        self._st = np.zeros(2)
        self._sgg = np.zeros((2, 2))
        self._sgt = np.zeros((2, 2))
        self._map = HandCorrection.identity()
        self._kept = []
        self._refresh_local()

    def add(self, measured_xy: ArrayLike, true_xy: ArrayLike) -> HandCorrection:
        """One pair in this map's input coordinates; the refitted map. A pair that is not
        finite or is on no table raises ValueError and leaves what was learned as it was; so
        does one whose fit would not be finite. A wrong but plausible pair is bounded instead."""
        g = np.asarray(measured_xy, dtype=np.float64).reshape(2)
        t = np.asarray(true_xy, dtype=np.float64).reshape(2)
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(t))):
            raise ValueError("a confirmation pair contains NaN or infinity")
        if max(float(np.abs(g).max()), float(np.abs(t).max())) > MAX_COORD_M:
            raise ValueError(
                f"a confirmation pair more than {MAX_COORD_M:g} m from the workplane origin"
            )
        before = (self.pairs, self._w, self._sg, self._st, self._sgg, self._sgt)
        lam = self.params.forgetting
        self._w = lam * self._w + 1.0
        self._sg = lam * self._sg + g
        self._st = lam * self._st + t
        self._sgg = lam * self._sgg + np.outer(g, g)
        self._sgt = lam * self._sgt + np.outer(g, t)
        self.pairs += 1
        fitted = self._fit()
        if not np.all(np.isfinite(fitted.matrix)):
            self.pairs, self._w, self._sg, self._st, self._sgg, self._sgt = before
            raise ValueError("the pair would make the correction non-finite")
        self._map = fitted
        kept = [(a, b, w * lam) for a, b, w in self._kept if w * lam >= MIN_PAIR_WEIGHT]
        self._kept = [*kept, (g, t, 1.0)][-MAX_PAIRS:]
        self._refresh_local()
        return self._map

    def _refresh_local(self) -> None:
        """The kept pairs' residuals after the affine map now in force."""
        if not self._kept:
            self._at, self._residual, self._weight = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
            return
        self._at = np.stack([a for a, _, _ in self._kept])
        truth = np.stack([b for _, b, _ in self._kept])
        self._residual = truth - self._map.apply(self._at)
        self._weight = np.array([w for _, _, w in self._kept])

    def _fit(self) -> HandCorrection:
        p = self.params
        w = self._w
        centre = self._sg / w
        mean_t = self._st / w
        linear = np.eye(2)
        if self.pairs >= p.min_affine_pairs:
            # Centred on the weighted mean of the measured points, the shift and the linear
            # part decouple; the ridge pulls the linear part toward the identity only.
            cxx = self._sgg - w * np.outer(centre, centre)
            cxy = self._sgt - np.outer(centre, self._st)
            ridge = p.ridge_m2 * w * np.eye(2)
            lt = np.linalg.solve(cxx + ridge, cxy + ridge)  # L transposed
            linear = bound_linear(lt.T, p.max_scale, p.max_rotation_deg)
        shift = mean_t - centre  # what the map does at the centre of the pairs
        norm = float(np.linalg.norm(shift))
        if norm > p.max_offset_m:
            shift *= p.max_offset_m / norm
        offset = centre + shift - linear @ centre
        return HandCorrection(np.hstack([linear, offset[:, None]]))


def invert(correction: HandCorrection, xy: ArrayLike) -> FloatArray:
    """The input point a map sends to `xy` (the bounded maps are always invertible)."""
    m = correction.matrix
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out: FloatArray = np.asarray(np.linalg.solve(m[:, :2], (p - m[:, 2]).T).T, np.float64)
    return out


class OnlineCorrection:
    """Both hands' online maps for one operator: reset when the operator changes."""

    def __init__(self, params: OnlineParams, hands: tuple[str, ...] = ("left", "right")) -> None:
        self.params = params
        self.hands = {h: HandOnline(params) for h in hands}
        self.operator: int | None = None

    def for_hand(self, hand: str) -> HandOnline | None:
        return self.hands.get(hand)

    def applies(self, hand: str) -> bool:
        """Whether the hand has learned anything (a map that is not the identity yet)."""
        h = self.hands.get(hand)
        return h is not None and h.pairs > 0

    def apply(self, hand: str, xy: ArrayLike) -> FloatArray:
        h = self.hands.get(hand)
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return p if h is None else h.apply(p)

    def confirm(self, hand: str, published_xy: ArrayLike, true_xy: ArrayLike) -> HandCorrection:
        """Learn from a confirmed point as published (this map applied): invert the map in
        force, then add the pair."""
        h = self.hands[hand]
        measured = h.invert(published_xy)[0]
        return h.add(measured, true_xy)

    def reset(self, hand: str | None = None) -> None:
        for name, h in self.hands.items():
            if hand is None or name == hand:
                h.reset()

    def observe_operator(self, track_id: int | None) -> bool:
        """The chosen operator's track this frame; True when it changed and the maps reset. No
        track (no one in view, a backend without tracking) keeps what was learned."""
        if track_id is None or track_id == self.operator:
            return False
        changed = self.operator is not None
        self.operator = track_id
        if changed:
            self.reset()
        return changed
