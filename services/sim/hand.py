"""The simulated hand: a palm, four two-segment fingers and a thumb, from the arm's joints.

The skeleton gives each hand a wrist and an index fingertip (the end of the hand segment). A
real detector sees a hand, so the renderer draws one and the truth names the fingertip it
draws: with the index extended (pointing) that is the skeleton's `*_index_tip`; in a loose fist
it is where the curled index ends. One function builds both, so colour, depth and truth agree.

The palm faces the body's midline when the arm hangs and turns toward the table as the hand
comes up to point (the component of "down and inward" across the hand's axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
DOWN = np.array([0.0, 0.0, -1.0])
#: How much "inward" (toward the body's midline) weighs against "down" for the palm's facing.
PALM_INWARD = 0.5

#: Per finger (index, middle, ring, pinky), in hand lengths: knuckle offset across the palm
#: toward the thumb, proximal and distal (middle + distal phalanx) lengths, radius.
FINGERS = np.array(
    [
        (0.04, 0.22, 0.20, 0.045),
        (-0.055, 0.24, 0.22, 0.046),
        (-0.15, 0.22, 0.20, 0.043),
        (-0.24, 0.18, 0.16, 0.038),
    ]
)
#: Loose fist: direction of the proximal and of the distal part, degrees from the hand's axis
#: toward the palm side; the index straightens as it extends.
FIST_MCP_DEG = 75.0
FIST_PIP_DEG = 200.0
KNUCKLE_ALONG = 0.5  # the knuckle row, hand lengths from the wrist
#: Thumb base, knuckle and tip (along, across toward the thumb, out of the palm), hand lengths.
THUMB = np.array([(0.12, 0.12, 0.03), (0.33, 0.19, 0.1), (0.47, 0.1, 0.24)])
THUMB_RADIUS = 0.05
PALM_CENTRE = (0.25, -0.06)  # along, across (hand lengths)
PALM_SEMI = (0.27, 0.2, 0.075)  # along, across, thickness


@dataclass(frozen=True)
class HandShape:
    """One hand, world frame. `axes` columns: along the hand, across toward the thumb, palm
    normal (out of the palm). Segments (phalanges, then the thumb) are capsules a-b of radius
    r: arrays (K, 3), (K, 3), (K,)."""

    palm_centre: F64
    axes: F64
    palm_semi: tuple[float, float, float]
    seg_a: F64
    seg_b: F64
    seg_r: F64
    index_tip: F64


def _unit(v: F64) -> F64:
    n = math.sqrt(float(v @ v))
    out: F64 = v / n if n > 1e-12 else v
    return out


def _cross(u: F64, v: F64) -> F64:
    return np.array(
        [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    )


def hand_axes(wrist: F64, tip: F64, outward: F64, right_hand: bool) -> F64:
    """Columns: along (wrist -> tip), across toward the thumb, palm normal."""
    d = _unit(tip - wrist)
    v = DOWN - PALM_INWARD * outward
    n = v - float(v @ d) * d
    if float(n @ n) < 1e-12:  # hand along "down and inward": any palm facing will do
        n = -outward - float(-outward @ d) * d
    n = _unit(n)
    thumb = _unit(_cross(n, d)) * (-1.0 if right_hand else 1.0)
    return np.stack([d, thumb, n], axis=1)


#: The curled fingers' bend, cosine and sine per finger (index, middle, ring, pinky), for the
#: proximal and distal parts; the index's entries are replaced by its extension.
_COS = np.cos(np.radians([FIST_MCP_DEG, FIST_PIP_DEG]))[:, None] * np.ones(len(FINGERS))
_SIN = np.sin(np.radians([FIST_MCP_DEG, FIST_PIP_DEG]))[:, None] * np.ones(len(FINGERS))


def hand_shape(
    wrist: F64, tip: F64, outward: F64, right_hand: bool, extension: float = 0.0
) -> HandShape:
    """The hand from the wrist and the extended index fingertip; `extension` 0 is a loose fist,
    1 the index pointing straight at `tip` (the other fingers stay curled)."""
    e = min(max(float(extension), 0.0), 1.0)
    length = math.sqrt(float((tip - wrist) @ (tip - wrist)))
    axes = hand_axes(wrist, tip, outward, right_hand)
    d, ts, n = axes[:, 0], axes[:, 1], axes[:, 2]
    across, lp, ld = FINGERS[:, 0], FINGERS[:, 1], FINGERS[:, 2]
    knuckles = wrist + length * (KNUCKLE_ALONG * d + across[:, None] * ts)
    # Every finger starts along the hand; the index runs from its knuckle to the skeleton's
    # fingertip when straight, its two parts in their usual proportion.
    dirs = np.empty((len(FINGERS), 3))
    dirs[:] = d
    straight = tip - knuckles[0]
    reach = math.sqrt(float(straight @ straight))
    dirs[0] = straight / reach
    lengths = np.array([lp, ld]) * length
    lengths[:, 0] = (lp[0] * reach / (lp[0] + ld[0]), ld[0] * reach / (lp[0] + ld[0]))
    cos, sin = _COS.copy(), _SIN.copy()
    for k, deg in enumerate((FIST_MCP_DEG, FIST_PIP_DEG)):
        angle = math.radians(deg) * (1.0 - e)
        cos[k, 0], sin[k, 0] = math.cos(angle), math.sin(angle)
    # Each finger bends in the plane of its direction and the palm normal.
    ni = n - (dirs @ n)[:, None] * dirs
    ni /= np.sqrt((ni * ni).sum(axis=1))[:, None]
    mids = knuckles + lengths[0][:, None] * (cos[0][:, None] * dirs + sin[0][:, None] * ni)
    ends = mids + lengths[1][:, None] * (cos[1][:, None] * dirs + sin[1][:, None] * ni)
    thumb = wrist + length * THUMB @ axes.T
    seg_a = np.concatenate([knuckles, mids, thumb[:2]])
    seg_b = np.concatenate([mids, ends, thumb[1:]])
    seg_r = length * _SEG_R
    centre = wrist + length * (PALM_CENTRE[0] * d + PALM_CENTRE[1] * ts)
    semi = (PALM_SEMI[0] * length, PALM_SEMI[1] * length, PALM_SEMI[2] * length)
    return HandShape(centre, axes, semi, seg_a, seg_b, seg_r, ends[0].copy())


#: Segment radii in hand lengths: proximal parts, distal parts (a little thinner), the thumb.
_SEG_R = np.concatenate([FINGERS[:, 3], 0.92 * FINGERS[:, 3], [THUMB_RADIUS, 0.9 * THUMB_RADIUS]])
