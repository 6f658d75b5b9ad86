"""Ray-cast renderer: shaded colour and aligned depth of the cell from one geometry.

The static cell (table, printed board, objects, floor, walls) is ray cast once, supersampled,
together with banks of noisy colour and depth frames. Per frame only the image rectangles of the
people are ray cast against capsules and ellipsoids, z-tested against the static depth and
composited, with noise slices from pre-generated banks: no per-frame random draws.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from services.sim.operator import PersonPose
from services.sim.scene import (
    CameraIntrinsics,
    camera_rotation,
    marker_centres_workplane,
    pixel_rays,
    project,
    transform,
    world_to_camera,
)
from settings.sim import SimConfig

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]
U16 = NDArray[np.uint16]

#: Direction toward the light, world frame: above the table, a little toward the camera side.
LIGHT_WORLD = np.array([-0.35, -0.55, 1.0]) / np.linalg.norm([-0.35, -0.55, 1.0])
AMBIENT = 0.38
DIFFUSE = 0.62
#: Share of a person's light lost where the surface turns away from the camera (the view
#: cosine goes to 0 at the silhouette), so limbs, head and fingers read as round.
SILHOUETTE_FALLOFF = 0.3
SUPERSAMPLE = 3  # odd, so the centre sub-sample is exactly the pixel centre (depth uses it)
TEXEL_M = 0.001  # board print resolution
_PAD = 64  # noise banks are this much larger than the image, for random offsets


# --- static geometry (world frame, many rays) --------------------------------------------


@dataclass(frozen=True)
class _Hit:
    t: F64  # ray length, inf for a miss
    normal: F64  # (N, 3)


def _rays_box(o: F64, d: F64, centre: F64, rot: F64, half: F64) -> _Hit:
    """Slab test against an oriented box (``rot`` columns are its axes)."""
    ol = (o - centre) @ rot
    dl = d @ rot
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dl
        t1 = (-half - ol) * inv
        t2 = (half - ol) * inv
    tlo = np.minimum(t1, t2)
    thi = np.maximum(t1, t2)
    tmin = np.nanmax(tlo, axis=1)
    tmax = np.nanmin(thi, axis=1)
    hit = (tmax >= tmin) & (tmin > 1e-6)
    t = np.where(hit, tmin, np.inf)
    axis = np.argmax(np.nan_to_num(tlo, nan=-np.inf), axis=1)
    nl = np.zeros_like(dl)
    rows = np.arange(len(d))
    nl[rows, axis] = -np.sign(dl[rows, axis])
    return _Hit(t, nl @ rot.T)


def _rays_plane(o: F64, d: F64, point: F64, normal: F64) -> _Hit:
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((point - o) @ normal) / (d @ normal)
    t = np.where(np.isfinite(t) & (t > 1e-6), t, np.inf)
    return _Hit(t, np.broadcast_to(normal, d.shape).copy())


def _rays_upright_cylinder(o: F64, d: F64, cx: float, cy: float, r: float, h: float) -> _Hit:
    """Cylinder standing on the table (z from 0 to h), side and top cap."""
    px, py = o[0] - cx, o[1] - cy
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = px * d[:, 0] + py * d[:, 1]
    c = px * px + py * py - r * r
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
        zs = o[2] + ts * d[:, 2]
        side = (disc > 0) & (ts > 1e-6) & (zs >= 0) & (zs <= h)
        tc = (h - o[2]) / d[:, 2]
    xc = px + tc * d[:, 0]
    yc = py + tc * d[:, 1]
    cap = (tc > 1e-6) & (xc * xc + yc * yc <= r * r)
    t_side = np.where(side, ts, np.inf)
    t_cap = np.where(cap, tc, np.inf)
    t = np.minimum(t_side, t_cap)
    n = np.zeros_like(d)
    use_side = t_side <= t_cap
    n[:, 0] = np.where(use_side, (px + ts * d[:, 0]) / r, 0.0)
    n[:, 1] = np.where(use_side, (py + ts * d[:, 1]) / r, 0.0)
    n[:, 2] = np.where(use_side, 0.0, 1.0)
    return _Hit(t, n)


Material = Callable[[F64, F64], F64]  # (points, normals) -> albedo (N, 3) in 0..1


def _solid(rgb: tuple[float, float, float]) -> Material:
    col = np.asarray(rgb, dtype=np.float64) / 255.0

    def albedo(p: F64, n: F64) -> F64:
        return np.broadcast_to(col, p.shape).copy()

    return albedo


def _wood(p: F64, grey: bool) -> F64:
    """Procedural table top: wood grain along x, or grey laminate with speckle."""
    x, y = p[:, 0], p[:, 1]
    fine = np.sin(x * 731.0 + y * 1319.0) * np.sin(x * 1753.0 - y * 877.0)
    if grey:
        v = 0.56 + 0.02 * fine + 0.015 * np.sin(x * 9.0 + y * 13.0)
        return np.stack([v, v * 1.01, v * 1.04], axis=1)
    warp = 0.012 * np.sin(x * 7.3 + 1.1) + 0.006 * np.sin(x * 23.0 + y * 3.0)
    ring = 0.5 + 0.5 * np.sin((y + warp) * 2.0 * math.pi * 28.0)
    ring = ring**3
    v = 0.78 - 0.12 * ring + 0.025 * fine + 0.04 * np.sin(x * 2.1 + y * 5.0)
    return np.stack([v * 0.80, v * 0.58, v * 0.38], axis=1)


class _BoardPrint:
    """The printed board: white paper, ArUco markers at true size (the corner markers and one
    at each target's centre), a ring and a number around each target."""

    def __init__(self, config: SimConfig) -> None:
        b = config.board
        self.config = config
        self.x0, self.y0 = -b.margin_m, -b.margin_m
        self.x1, self.y1 = b.width_m + b.margin_m, b.height_m + b.margin_m
        cols = round((self.x1 - self.x0) / TEXEL_M)
        rows = round((self.y1 - self.y0) / TEXEL_M)
        tex = np.full((rows, cols, 3), 236, dtype=np.uint8)
        ink = (25, 25, 30)
        for name, (tx, ty) in b.targets.items():
            c = self._texel(tx, ty)
            r_px = round(b.ring_radius_m(name) / TEXEL_M)
            cv2.circle(tex, c, r_px, ink, 3, cv2.LINE_AA)
            if name in b.target_marker_ids:  # ticks outside the ring point at the marker centre
                for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    a = (c[0] + dx * (r_px - 4), c[1] + dy * (r_px - 4))
                    e = (c[0] + dx * (r_px + 8), c[1] + dy * (r_px + 8))
                    cv2.line(tex, a, e, ink, 2, cv2.LINE_AA)
            else:
                cv2.circle(tex, c, max(2, r_px // 4), (200, 30, 30), -1, cv2.LINE_AA)
                arm = r_px + 6
                cv2.line(tex, (c[0] - arm, c[1]), (c[0] + arm, c[1]), ink, 1, cv2.LINE_AA)
                cv2.line(tex, (c[0], c[1] - arm), (c[0], c[1] + arm), ink, 1, cv2.LINE_AA)
            label = name[1:] if name[:1] == "T" and name[1:].isdigit() else name
            org = (c[0] + r_px + 4, c[1] - r_px + 2)
            cv2.putText(tex, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.8, ink, 2, cv2.LINE_AA)
        self.texture = tex.astype(np.float64) / 255.0
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, b.dictionary))
        cells = int(dictionary.markerSize) + 2

        def bits(mid: int) -> NDArray[np.bool_]:
            out: NDArray[np.bool_] = (
                cv2.aruco.generateImageMarker(dictionary, mid, cells, borderBits=1) > 127
            )
            return out

        corners = marker_centres_workplane(config)
        #: (white bits, centre x, centre y, side) of every printed marker, workplane metres.
        self.markers = [
            (bits(mid), float(corners[mid][0]), float(corners[mid][1]), b.marker_size_m)
            for mid in b.marker_ids
        ] + [
            (bits(mid), x, y, b.target_marker_size_m) for mid, (x, y) in b.target_markers().values()
        ]

    def _texel(self, x: float, y: float) -> tuple[int, int]:
        return round((x - self.x0) / TEXEL_M), round((self.y1 - y) / TEXEL_M)

    def inside(self, p: F64) -> NDArray[np.bool_]:
        x, y = p[:, 0], p[:, 1]
        out: NDArray[np.bool_] = (x >= self.x0) & (x < self.x1) & (y >= self.y0) & (y < self.y1)
        return out

    def albedo(self, p: F64) -> F64:
        """Colour of the print at board points (all inside the board)."""
        rows, cols = self.texture.shape[:2]
        c = np.clip(((p[:, 0] - self.x0) / TEXEL_M).astype(np.int64), 0, cols - 1)
        r = np.clip(((self.y1 - p[:, 1]) / TEXEL_M).astype(np.int64), 0, rows - 1)
        out = self.texture[r, c].copy()
        for bits, cx, cy, s in self.markers:
            n = bits.shape[0]
            u = (p[:, 0] - (cx - s / 2)) / s
            v = ((cy + s / 2) - p[:, 1]) / s
            m = (u >= 0) & (u < 1) & (v >= 0) & (v < 1)
            if not np.any(m):
                continue
            bc = np.minimum((u[m] * n).astype(np.int64), n - 1)
            br = np.minimum((v[m] * n).astype(np.int64), n - 1)
            white = bits[br, bc]
            out[m] = np.where(white[:, None], 0.94, 0.04)
        return out


@dataclass(frozen=True)
class _StaticPrim:
    name: str
    hit: Callable[[F64, F64], _Hit]
    material: Callable[[F64, F64], F64]
    corners: F64 | None = None  # world bounding-box corners; None = unbounded


def _box_prim(name: str, centre: F64, rot: F64, half: F64, material: Material) -> _StaticPrim:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = centre + (signs * half) @ rot.T

    def hit(o: F64, d: F64) -> _Hit:
        return _rays_box(o, d, centre, rot, half)

    return _StaticPrim(name, hit, material, corners)


def _cylinder_prim(
    name: str, cx: float, cy: float, r: float, h: float, material: Material
) -> _StaticPrim:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])
    corners = np.array([cx, cy, 0.0]) + signs * np.array([r, r, h])

    def hit(o: F64, d: F64) -> _Hit:
        return _rays_upright_cylinder(o, d, cx, cy, r, h)

    return _StaticPrim(name, hit, material, corners)


def _plane_prim(name: str, point: F64, normal: F64, material: Material) -> _StaticPrim:
    def hit(o: F64, d: F64) -> _Hit:
        return _rays_plane(o, d, point, normal)

    return _StaticPrim(name, hit, material)


def _yaw(deg: float) -> F64:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0, 0, 1]])


def _static_prims(config: SimConfig) -> list[_StaticPrim]:
    """Table (with the printed board on top), legs, floor, walls and the objects."""
    tb = config.table
    floor_z = -tb.height_m
    board = _BoardPrint(config)
    grey = tb.texture == "grey"

    def top_material(p: F64, n: F64) -> F64:
        out = _wood(p, grey)
        on_top = (n[:, 2] > 0.5) & (np.abs(p[:, 2]) < 1e-3)
        on_board = on_top & board.inside(p)
        if np.any(on_board):
            out[on_board] = board.albedo(p[on_board])
        out[~on_top] *= 0.7
        return out

    def floor_material(p: F64, n: F64) -> F64:
        gx = np.abs(((p[:, 0] + 10.0) % 0.5) - 0.25) > 0.245
        gy = np.abs(((p[:, 1] + 10.0) % 0.5) - 0.25) > 0.245
        v = 0.50 + 0.02 * np.sin(p[:, 0] * 311.0) * np.sin(p[:, 1] * 297.0)
        v = np.where(gx | gy, 0.40, v)
        return np.stack([v, v * 0.99, v * 0.96], axis=1)

    def wall_material(p: F64, n: F64) -> F64:
        v = np.where(p[:, 2] < floor_z + 0.12, 0.45, 0.80)
        return np.stack([v, v * 0.97, v * 0.90], axis=1)

    (xa, xb), (ya, yb) = tb.x_range, tb.y_range
    eye3 = np.eye(3)
    prims = [
        _box_prim(
            "table",
            np.array([(xa + xb) / 2, (ya + yb) / 2, -tb.thickness_m / 2]),
            eye3,
            np.array([(xb - xa) / 2, (yb - ya) / 2, tb.thickness_m / 2]),
            top_material,
        )
    ]
    leg_h = tb.height_m - tb.thickness_m
    for lx in (xa + 0.06, xb - 0.06):
        for ly in (ya + 0.06, yb - 0.06):
            prims.append(
                _box_prim(
                    "leg",
                    np.array([lx, ly, floor_z + leg_h / 2]),
                    eye3,
                    np.array([0.025, 0.025, leg_h / 2]),
                    _solid((80, 80, 88)),
                )
            )
    prims.append(
        _plane_prim(
            "floor", np.array([0.0, 0.0, floor_z]), np.array([0.0, 0.0, 1.0]), floor_material
        )
    )
    for point, normal in (
        ((0.0, tb.wall_y_m, 0.0), (0.0, -1.0, 0.0)),
        ((xa - 1.3, 0.0, 0.0), (1.0, 0.0, 0.0)),
        ((xb + 1.3, 0.0, 0.0), (-1.0, 0.0, 0.0)),
    ):
        prims.append(_plane_prim("wall", np.array(point), np.array(normal), wall_material))
    for obj in config.objects:
        mat = _solid((float(obj.color[0]), float(obj.color[1]), float(obj.color[2])))
        if obj.shape == "cylinder":
            prims.append(
                _cylinder_prim(
                    obj.id, obj.position[0], obj.position[1], obj.size[0] / 2, obj.size[2], mat
                )
            )
        else:
            centre = np.array([obj.position[0], obj.position[1], obj.size[2] / 2])
            prims.append(_box_prim(obj.id, centre, _yaw(obj.yaw_deg), np.array(obj.size) / 2, mat))
    return prims


def _fine_intrinsics(intr: CameraIntrinsics, ss: int) -> CameraIntrinsics:
    """The same camera on an ss x ss sub-pixel grid (pixel centres stay at integers)."""
    return CameraIntrinsics(
        width=intr.width * ss,
        height=intr.height * ss,
        fx=intr.fx * ss,
        fy=intr.fy * ss,
        ppx=(intr.ppx + 0.5) * ss - 0.5,
        ppy=(intr.ppy + 0.5) * ss - 0.5,
        model=intr.model,
        coeffs=intr.coeffs,
    )


def _prim_rect(
    prim: _StaticPrim, fine: CameraIntrinsics, w2c: F64
) -> tuple[int, int, int, int] | None:
    """Sub-pixel rectangle (x0, y0, x1, y1) a bounded primitive can cover, None = anywhere."""
    if prim.corners is None:
        return None
    pc = transform(w2c, prim.corners)
    if np.any(pc[:, 2] <= 0.05):
        return None
    uv = project(fine, pc)
    x0 = max(math.floor(float(uv[:, 0].min())) - 4, 0)
    y0 = max(math.floor(float(uv[:, 1].min())) - 4, 0)
    x1 = min(math.ceil(float(uv[:, 0].max())) + 5, fine.width)
    y1 = min(math.ceil(float(uv[:, 1].max())) + 5, fine.height)
    return x0, y0, max(x1, x0), max(y1, y0)


def render_static(config: SimConfig, intr: CameraIntrinsics) -> tuple[F32, F32]:
    """Clean colour (H, W, 3) in 0..255 and z-depth (H, W) in metres (inf = nothing)."""
    ss = SUPERSAMPLE
    fine = _fine_intrinsics(intr, ss)
    rays_cam = pixel_rays(fine)
    w2c = world_to_camera(config)
    r_cw = camera_rotation(config.camera)
    origin = np.asarray(config.camera.position, dtype=np.float64)
    prims = _static_prims(config)
    rects = [_prim_rect(p, fine, w2c) for p in prims]
    hh, ww = fine.height, fine.width
    color = np.zeros((hh, ww, 3), dtype=np.float32)
    zfull = np.zeros((hh, ww), dtype=np.float32)
    chunk = max(1, 150_000 // ww)
    for r0 in range(0, hh, chunk):
        r1 = min(r0 + chunk, hh)
        dc = rays_cam[r0:r1].astype(np.float64)
        dw = dc @ r_cw  # camera -> world directions
        rows = r1 - r0
        best = np.full((rows, ww), np.inf)
        normal = np.zeros((rows, ww, 3))
        which = np.full((rows, ww), -1)
        for k, (prim, rect) in enumerate(zip(prims, rects, strict=True)):
            if rect is None:
                ys, xs = slice(0, rows), slice(0, ww)
            else:
                ya, yb = max(rect[1], r0) - r0, min(rect[3], r1) - r0
                if yb <= ya or rect[2] <= rect[0]:
                    continue
                ys, xs = slice(ya, yb), slice(rect[0], rect[2])
            d = dw[ys, xs]
            hit = prim.hit(origin, d.reshape(-1, 3))
            t = hit.t.reshape(d.shape[:2])
            closer = t < best[ys, xs]
            best[ys, xs][closer] = t[closer]
            normal[ys, xs][closer] = hit.normal.reshape(d.shape)[closer]
            which[ys, xs][closer] = k
        flat_best = best.reshape(-1)
        flat_dw = dw.reshape(-1, 3)
        flat_n = normal.reshape(-1, 3)
        flat_which = which.reshape(-1)
        pts = origin + np.where(np.isfinite(flat_best), flat_best, 0.0)[:, None] * flat_dw
        albedo = np.zeros_like(flat_dw)
        for k, prim in enumerate(prims):
            m = flat_which == k
            if np.any(m):
                albedo[m] = prim.material(pts[m], flat_n[m])
        shade = AMBIENT + DIFFUSE * np.clip(flat_n @ LIGHT_WORLD, 0.0, 1.0)
        rgb = np.clip(albedo * shade[:, None] * 255.0, 0, 255)
        rgb[flat_which < 0] = 0.0
        color[r0:r1] = rgb.reshape(rows, ww, 3)
        zfull[r0:r1] = best * dc[..., 2]
    small = cv2.resize(color, (intr.width, intr.height), interpolation=cv2.INTER_AREA)
    z = zfull[ss // 2 :: ss, ss // 2 :: ss].copy()
    return small.astype(np.float32), z


# --- people (camera frame, per frame) ------------------------------------------------------


@dataclass(frozen=True)
class Capsule:
    """Segments a-b swept by radius r (camera frame): a limb, the neck, the shoulder girdle; or
    a group of small ones hit in one pass (a hand's fingers, the brows and lips), each with its
    colour. Arrays are (K, 3), (K, 3), (K,) and albedo (K, 3) or (3,) for one colour; one
    segment comes from `Capsule.one`."""

    a: F64
    b: F64
    r: F64
    albedo: F64

    @classmethod
    def one(cls, a: F64, b: F64, r: float, albedo: F64) -> Capsule:
        """A single segment."""
        return cls(a[None], b[None], np.array([r]), albedo)


@dataclass(frozen=True)
class Ellipsoid:
    """Oriented ellipsoids (camera frame): torso, pelvis, head, hair, palm; or a group hit in
    one pass (the face's nose and eyes, the ears), each with its colour. Centres (K, 3), maps
    (K, 3, 3), albedo (K, 3) or (3,) for one colour; one comes from `Ellipsoid.one`."""

    c: F64
    m: F64  # maps camera-frame offsets from c into the unit sphere
    albedo: F64

    @classmethod
    def one(cls, c: F64, m: F64, albedo: F64) -> Ellipsoid:
        """A single ellipsoid."""
        return cls(c[None], m[None], albedo)


Primitive = Capsule | Ellipsoid
_SCLERA = np.array([0.8, 0.77, 0.74])  # in the shade of the brow
_IRIS = np.array([0.2, 0.13, 0.09])
_LIPS = np.array([0.8, 0.56, 0.55])  # times the skin colour


def person_primitives(pose: PersonPose, world_to_cam: F64) -> list[Primitive]:
    """The body as capsules (limbs, neck, shoulders, fingers, brows, lips) and ellipsoids
    (torso, pelvis, head, hair, nose, eyes, ears, palms)."""
    names = list(pose.joints)
    j = dict(zip(names, transform(world_to_cam, np.stack(list(pose.joints.values()))), strict=True))
    rot = world_to_cam[:3, :3]
    h = pose.body.height
    pal = pose.palette
    shirt = np.asarray(pal.shirt, dtype=np.float64) / 255.0
    trousers = np.asarray(pal.trousers, dtype=np.float64) / 255.0
    skin = np.asarray(pal.skin, dtype=np.float64) / 255.0
    hair = np.asarray(pal.hair, dtype=np.float64) / 255.0
    torso_cam = rot @ pose.torso_rotation
    head_cam = rot @ pose.head_rotation

    def ell(centre: F64, axes: F64, semi: tuple[float, float, float], col: F64) -> Ellipsoid:
        m = np.diag(1.0 / np.asarray(semi)) @ axes.T
        return Ellipsoid.one(centre, m, col)

    pelvis_world = pose.joints["pelvis"]
    torso_c = transform(
        world_to_cam, pelvis_world + pose.torso_rotation @ np.array([0, 0, 0.17 * h])
    )
    head_c = j["head_centre"]
    head_semi = (0.046 * h, 0.057 * h, 0.066 * h)

    prims: list[Primitive] = [
        ell(torso_c, torso_cam, (0.092 * h, 0.058 * h, 0.165 * h), shirt),
        ell(
            transform(world_to_cam, pelvis_world + np.array([0.0, 0.0, 0.015 * h])),
            torso_cam,  # the pelvis follows the small forward lean too
            (0.098 * h, 0.06 * h, 0.075 * h),
            trousers,
        ),
        Capsule.one(j["right_shoulder"], j["left_shoulder"], 0.024 * h, shirt),
        Capsule.one(j["neck"], j["head_pivot"], 0.028 * h, skin),
        ell(head_c, head_cam, head_semi, skin),
        # Hair over the top and back of the head, the hairline some 7 cm above the eyes.
        ell(
            head_c + head_cam @ np.array([0.0, -0.002, 0.012]),
            head_cam,
            (0.049 * h, 0.053 * h, 0.066 * h),
            hair,
        ),
        *_face(j, head_c, head_cam, head_semi, h, skin, hair),
    ]
    for side in ("right", "left"):
        prims += [
            Capsule.one(j[f"{side}_hip"], j[f"{side}_knee"], 0.04 * h, trousers),
            Capsule.one(j[f"{side}_knee"], j[f"{side}_ankle"], 0.03 * h, trousers),
            Capsule.one(j[f"{side}_shoulder"], j[f"{side}_elbow"], 0.023 * h, shirt),
            Capsule.one(j[f"{side}_elbow"], j[f"{side}_wrist"], 0.019 * h, skin),
        ]
        prims += _hand_primitives(pose, side, world_to_cam, skin)
    return prims


def _face_points(semi: tuple[float, float, float], xzi: F64) -> F64:
    """Points (N, 3) `inset` behind the head ellipsoid's front surface at (x, z), from rows
    (x, z, inset) in head coordinates from the head centre (x right, y forward, z up)."""
    sx, sy, sz = semi
    x, z, inset = xzi.T
    q = np.maximum(1.0 - (x / sx) ** 2 - (z / sz) ** 2, 0.0)
    return np.stack([x, sy * np.sqrt(q) - inset, z], axis=1)


def _face(
    j: dict[str, F64],
    head_c: F64,
    head_cam: F64,
    semi: tuple[float, float, float],
    h: float,
    skin: F64,
    hair: F64,
) -> list[Primitive]:
    """Nose and eyes (white and iris, proud of the face where the eye joints are) as one group;
    the bridge of the nose, the lips, brows and lash lines as another (each group hit in one pass
    over the few pixels its members share); the ears on their own (far apart: a shared block
    would be mostly empty)."""
    eyes = head_cam.T @ (np.stack([j["right_eye"], j["left_eye"]]) - head_c).T  # (3, 2)
    (rx, lx), (rz, lz) = eyes[0].tolist(), eyes[2].tolist()
    # Rows (x, z, inset): sclera x2, iris x2, then the lines' starts and ends.
    rows = np.array(
        [
            (rx, rz, 0.004),
            (lx, lz, 0.004),
            (rx, rz, 0.001),
            (lx, lz, 0.001),
            (0.0, 0.0, 0.004),  # nose bridge
            (-0.013 * h, -0.039 * h, 0.003),  # lips
            *((x * 0.45, z + 0.011 * h, 0.0015) for x, z in ((rx, rz), (lx, lz))),  # brows
            *((x - 0.0065 * h, z + 0.0028 * h, 0.0) for x, z in ((rx, rz), (lx, lz))),  # lashes
            (0.013 * h, -0.039 * h, 0.003),  # lips' other end
            *((x * 1.6, z + 0.0095 * h, 0.002) for x, z in ((rx, rz), (lx, lz))),
            *((x + 0.0065 * h, z + 0.0028 * h, 0.0) for x, z in ((rx, rz), (lx, lz))),
        ]
    )
    pts = head_c + _face_points(semi, rows) @ head_cam.T
    nose_end = j["nose"] + head_cam @ np.array([0.0, 0.004, 0.012])
    # diag(1 / semi) @ head_cam.T for the nose, the eye whites and the irises.
    inv = 1.0 / (h * np.array([(0.011, 0.011, 0.014), (0.008, 0.0037, 0.0037), (0.0035,) * 3]))
    nose_m, sclera_m, iris_m = (head_cam.T * v[:, None] for v in inv)
    blobs = Ellipsoid(
        np.concatenate([j["nose"][None], pts[:4]]),
        np.stack([nose_m, sclera_m, sclera_m, iris_m, iris_m]),
        np.array([skin * 0.95, _SCLERA, _SCLERA, _IRIS, _IRIS]),
    )
    ear_m = np.diag(1.0 / np.array([0.005 * h, 0.009 * h, 0.017 * h])) @ head_cam.T
    ear_off = np.array([[s * 0.0475 * h, -0.0086 * h, -0.005 * h] for s in (1.0, -1.0)])
    ears = [Ellipsoid.one(c, ear_m, skin * 0.93) for c in head_c + ear_off @ head_cam.T]
    lines = Capsule(
        pts[4:10],
        np.concatenate([nose_end[None], pts[10:15]]),
        np.array([4.0, 3.2, 2.0, 2.0, 0.8, 0.8]) * 0.001 * h,
        np.array([skin * 0.97, skin * _LIPS, hair, hair, hair, hair]),
    )
    return [blobs, lines, *ears]


def _hand_primitives(pose: PersonPose, side: str, world_to_cam: F64, skin: F64) -> list[Primitive]:
    """Palm, then fingers and thumb as one group, of one hand (services.sim.hand), camera frame."""
    shape = pose.hands[side]
    axes = world_to_cam[:3, :3] @ shape.axes
    m = np.diag(1.0 / np.asarray(shape.palm_semi)) @ axes.T
    fingers = Capsule(
        transform(world_to_cam, shape.seg_a),
        transform(world_to_cam, shape.seg_b),
        shape.seg_r,
        skin,
    )
    return [Ellipsoid.one(transform(world_to_cam, shape.palm_centre), m, skin), fingers]


class _Rays:
    """Per-pixel unit rays, channel-first (3, H, W) for block slicing, and their dot with the
    light direction (a constant in the camera frame, so Lambert shading is one multiply-add)."""

    def __init__(self, intr: CameraIntrinsics, light_cam: F64) -> None:
        r = pixel_rays(intr)
        self.xyz: F32 = np.ascontiguousarray(np.moveaxis(r, -1, 0))
        self.z: F32 = self.xyz[2]
        self.dl: F32 = np.einsum("i,ijk->jk", light_cam.astype(np.float32), self.xyz)


#: Ray length (inf: missed), light cosine, view cosine, and which of the K primitives was hit
#: (None when K is 1).
Hit = tuple[F32, F32, F32, NDArray[np.intp] | None]


def _capsule_hit(xyz: F32, dl: F32, cap: Capsule, light: F64) -> Hit:
    """Ray length, Lambert cosine and view cosine (n . -d) for capsules (inf/garbage where missed).

    ``xyz`` holds the unit rays (3, h, w) of a pixel block; the camera is the ray origin. One
    capsule takes the scalar path; a group is hit in one vectorised pass over the group's block
    (a finger's few pixels cost less than the overhead of its own numpy calls).
    """
    if len(cap.r) == 1:
        return (*_one_capsule(xyz, dl, cap.a[0], cap.b[0], float(cap.r[0]), light), None)
    a, b, r = cap.a, cap.b, cap.r
    k = len(r)
    ba = b - a
    baba_k = np.einsum("ki,ki->k", ba, ba)
    baoa_k = -np.einsum("ki,ki->k", ba, a)
    oaoa_k = np.einsum("ki,ki->k", a, a)
    rr = r * r
    consts = np.stack(
        [
            baba_k,
            baoa_k,
            baba_k * oaoa_k - baoa_k * baoa_k - rr * baba_k,
            oaoa_k - rr,
            np.einsum("ki,ki->k", b, b) - rr,
            a @ light,
            ba @ light,
            1.0 / r,
        ]
    ).astype(np.float32)
    baba, baoa, c_body, c_a, c_b = consts[:5, :, None, None]
    dots = np.einsum("ni,ijk->njk", np.concatenate([ba, a]).astype(np.float32), xyz)
    bard, rda = dots[:k], dots[k:]
    big_a = baba - bard * bard
    big_b = rda * -baba
    big_b -= bard * baoa
    h = big_b * big_b
    h -= big_a * c_body
    t = -big_b - np.sqrt(h)
    t /= big_a
    y = bard * t
    y += baoa
    t[(y <= 0) | (y >= baba)] = np.nan
    rdb = bard + rda
    for dc, cc in ((rda, c_a), (rdb, c_b)):
        t = np.fmin(t, dc - np.sqrt(dc * dc - cc))
    t[~(t > 0)] = np.inf
    which = np.argmin(t, axis=0)
    pick = which[None]
    t1 = np.take_along_axis(t, pick, axis=0)[0]
    # Shading of the nearest member only.
    bard1 = np.take_along_axis(bard, pick, axis=0)[0]
    rda1 = np.take_along_axis(rda, pick, axis=0)[0]
    baba1, baoa1, a_l1, ba_l1, inv_r1 = consts[[0, 1, 5, 6, 7]][:, which]
    s = t1 * bard1
    s += baoa1
    s /= baba1
    np.clip(s, 0.0, 1.0, out=s)
    cos = t1 * dl
    cos -= a_l1
    cos -= s * ba_l1
    cos *= inv_r1
    view = s * bard1
    view += rda1
    view -= t1
    view *= inv_r1
    return t1, cos, view, which


def _one_capsule(xyz: F32, dl: F32, a: F64, b: F64, r: float, light: F64) -> tuple[F32, F32, F32]:
    ba = b - a
    baba = float(ba @ ba)
    f = np.float32
    bard, rda = np.einsum("ni,ijk->njk", np.stack([ba, a]).astype(np.float32), xyz)
    baoa = -float(ba @ a)
    oaoa = float(a @ a)
    # Cylinder body: A t^2 + 2 B t + C = 0 (Quilez), origin at the camera.
    big_a = f(baba) - bard * bard
    big_b = rda * f(-baba)
    big_b -= bard * f(baoa)
    h = big_b * big_b
    h -= big_a * f(baba * oaoa - baoa * baoa - r * r * baba)
    t = -big_b - np.sqrt(h)
    t /= big_a
    y = bard * t
    y += f(baoa)
    t[(y <= 0) | (y >= baba)] = np.nan
    # End spheres.
    rdb = bard + rda  # d . b = d . a + d . ba
    for dc, cc in ((rda, oaoa), (rdb, float(b @ b))):
        t = np.fmin(t, dc - np.sqrt(dc * dc - f(cc - r * r)))
    t[~(t > 0)] = np.inf
    # Normal from the nearest axis point q = a + s ba: n = (t d - q) / r, so
    # n.L = (t d.L - a.L - s ba.L) / r and n.(-d) = (d.a + s d.ba - t) / r.
    s = t * bard
    s += f(baoa)
    s *= f(1.0 / baba)
    np.clip(s, 0.0, 1.0, out=s)
    inv_r = f(1.0 / r)
    cos = t * dl
    cos -= f(a @ light)
    cos -= s * f(ba @ light)
    cos *= inv_r
    view = s * bard
    view += rda
    view -= t
    view *= inv_r
    return t, cos, view


def _ellipsoid_hit(xyz: F32, e: Ellipsoid, light: F64) -> Hit:
    """Ray length, Lambert cosine and view cosine for ellipsoids (inf/garbage where missed); a
    group in one vectorised pass, as for capsules."""
    if len(e.c) == 1:
        return (*_one_ellipsoid(xyz, e.c[0], e.m[0], light), None)
    k = len(e.c)
    oc = -np.einsum("kij,kj->ki", e.m, e.c)  # the camera in each unit-sphere space
    mt = e.m.transpose(0, 2, 1).reshape(k, 9)
    ml = e.m @ light
    consts = np.concatenate([oc.T, [np.einsum("ki,ki->k", oc, oc) - 1.0], mt.T, ml.T])
    consts = consts.astype(np.float32)
    ox, oy, oz, c0 = consts[:4, :, None, None]
    d = np.einsum("ni,ijk->njk", e.m.reshape(-1, 3).astype(np.float32), xyz)
    dx, dy, dz = d[0::3], d[1::3], d[2::3]
    qa = dx * dx + dy * dy + dz * dz
    qb = dx * ox + dy * oy + dz * oz
    h = qb * qb - qa * c0
    t = -qb - np.sqrt(h)
    t /= qa
    t[~(t > 0)] = np.inf
    which = np.argmin(t, axis=0)
    pick = which[None]
    t1 = np.take_along_axis(t, pick, axis=0)[0]
    # The nearest member's unit-sphere point q and shading: n = M^T q / |M^T q|,
    # n.L = q.(M L) / |M^T q|, n.(-d) = -q.(M d) / |M^T q|.
    ddx, ddy, ddz = (np.take_along_axis(x, pick, axis=0)[0] for x in (dx, dy, dz))
    c = consts[:, which]  # every member constant, per pixel
    px, py, pz = c[0] + t1 * ddx, c[1] + t1 * ddy, c[2] + t1 * ddz
    nx = c[4] * px + c[5] * py + c[6] * pz
    ny = c[7] * px + c[8] * py + c[9] * pz
    nz = c[10] * px + c[11] * py + c[12] * pz
    inv_n = nx * nx + ny * ny + nz * nz
    np.sqrt(inv_n, out=inv_n)
    np.divide(1.0, inv_n, out=inv_n)
    cos = px * c[13] + py * c[14] + pz * c[15]
    cos *= inv_n
    view = px * ddx + py * ddy + pz * ddz
    view *= -inv_n
    return t1, cos, view, which


def _one_ellipsoid(xyz: F32, c: F64, m64: F64, light: F64) -> tuple[F32, F32, F32]:
    m = m64.astype(np.float32)
    oc = (-(m64 @ c)).astype(np.float32)  # the camera in unit-sphere space
    dx, dy, dz = np.einsum("ni,ijk->njk", m, xyz)
    qa = dx * dx + dy * dy + dz * dz
    qb = dx * oc[0] + dy * oc[1] + dz * oc[2]
    h = qb * qb - qa * np.float32(float(oc @ oc) - 1.0)
    t = -qb - np.sqrt(h)
    t /= qa
    t[~(t > 0)] = np.inf
    # Gradient direction M^T q at the unit-sphere point q; n.L = q.(M L) / |M^T q| and
    # n.(-d) = -q.(M d) / |M^T q|.
    px, py, pz = oc[0] + t * dx, oc[1] + t * dy, oc[2] + t * dz
    mt = m.T
    nx = mt[0, 0] * px + mt[0, 1] * py + mt[0, 2] * pz
    ny = mt[1, 0] * px + mt[1, 1] * py + mt[1, 2] * pz
    nz = mt[2, 0] * px + mt[2, 1] * py + mt[2, 2] * pz
    inv_n = nx * nx + ny * ny + nz * nz
    np.sqrt(inv_n, out=inv_n)
    np.divide(1.0, inv_n, out=inv_n)
    ml = (m64 @ light).astype(np.float32)
    cos = px * ml[0] + py * ml[1] + pz * ml[2]
    cos *= inv_n
    view = px * dx + py * dy + pz * dz
    view *= -inv_n
    return t, cos, view


_BOX_SIGNS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=bool)


def _rects(intr: CameraIntrinsics, lo: F64, hi: F64) -> list[tuple[int, int, int, int] | None]:
    """Pixel rectangles (x0, y0, x1, y1) covering camera-frame boxes (N, 3) lo..hi, clipped."""
    corners = np.where(_BOX_SIGNS[None], hi[:, None, :], lo[:, None, :])  # (N, 8, 3)
    ahead = lo[:, 2] >= 0.05
    corners[~ahead, :, 2] = 1.0  # placeholder depth; these boxes get no rectangle
    uv = project(intr, corners.reshape(-1, 3)).reshape(-1, 8, 2)
    x0 = np.maximum(np.floor(uv[:, :, 0].min(axis=1)) - 2, 0).astype(np.int64)
    y0 = np.maximum(np.floor(uv[:, :, 1].min(axis=1)) - 2, 0).astype(np.int64)
    x1 = np.minimum(np.ceil(uv[:, :, 0].max(axis=1)) + 3, intr.width).astype(np.int64)
    y1 = np.minimum(np.ceil(uv[:, :, 1].max(axis=1)) + 3, intr.height).astype(np.int64)
    keep = (ahead & (x1 > x0) & (y1 > y0)).tolist()
    rows = zip(x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist(), strict=True)
    return [r if k else None for r, k in zip(rows, keep, strict=True)]


def _prim_boxes(prims: Sequence[Primitive]) -> tuple[F64, F64]:
    """Tight camera-frame axis-aligned bounding boxes (N, 3) lo and hi of primitives (of all
    members of a group), in one pass over every member."""
    caps = [p for p in prims if isinstance(p, Capsule)]
    ells = [p for p in prims if isinstance(p, Ellipsoid)]
    lo = np.empty((len(prims), 3))
    hi = np.empty((len(prims), 3))
    if caps:
        a = np.concatenate([p.a for p in caps])
        b = np.concatenate([p.b for p in caps])
        r = np.concatenate([p.r for p in caps])[:, None]
        starts = np.cumsum([0] + [len(p.r) for p in caps[:-1]])
        rows = [i for i, p in enumerate(prims) if isinstance(p, Capsule)]
        lo[rows] = np.minimum.reduceat(np.minimum(a, b) - r, starts)
        hi[rows] = np.maximum.reduceat(np.maximum(a, b) + r, starts)
    if ells:
        c = np.concatenate([p.c for p in ells])
        # Half extent along camera axis i is |row i of M^-1|.
        half = np.linalg.norm(np.linalg.inv(np.concatenate([p.m for p in ells])), axis=2)
        starts = np.cumsum([0] + [len(p.c) for p in ells[:-1]])
        rows = [i for i, p in enumerate(prims) if isinstance(p, Ellipsoid)]
        lo[rows] = np.minimum.reduceat(c - half, starts)
        hi[rows] = np.maximum.reduceat(c + half, starts)
    return lo, hi


@dataclass
class RenderOutput:
    """One rendered frame plus the clean z-buffer pieces (for occlusion truth)."""

    color: U8
    depth: U16
    static_z: F32
    region: tuple[int, int] = (0, 0)  # (x0, y0) of the people's rectangle
    region_z: F32 | None = None  # people's clean z there, inf elsewhere

    def z_at(self, u: int, v: int) -> float:
        """Clean (noise-free) z of the nearest surface at pixel (u, v), inf for none."""
        z = float(self.static_z[v, u])
        if self.region_z is not None:
            x0, y0 = self.region
            hh, ww = self.region_z.shape
            if 0 <= v - y0 < hh and 0 <= u - x0 < ww:
                z = min(z, float(self.region_z[v - y0, u - x0]))
        return z

    def zbuffer(self) -> F32:
        """The whole clean z-buffer (metres, inf = nothing); built on request."""
        out = self.static_z.copy()
        if self.region_z is not None:
            x0, y0 = self.region
            hh, ww = self.region_z.shape
            np.minimum(
                out[y0 : y0 + hh, x0 : x0 + ww], self.region_z, out=out[y0 : y0 + hh, x0 : x0 + ww]
            )
        return out


class CellRenderer:
    """Renders frames of a cell: static scene cached once, people ray cast per frame."""

    def __init__(self, config: SimConfig, intr: CameraIntrinsics) -> None:
        self.config = config
        self.intr = intr
        self.w2c = world_to_camera(config)
        self.light_cam = self.w2c[:3, :3] @ LIGHT_WORLD
        self.rays = _Rays(intr, self.light_cam)
        self.static_rgb, self.static_z = render_static(config, intr)
        cam = config.camera
        self._units = np.float32(1.0 / cam.depth_scale)
        self._make_banks()

    # --- noise banks ---------------------------------------------------------------------

    def _quantise(self, z: F32) -> U16:
        cam = self.config.camera
        valid = np.isfinite(z) & (z >= cam.min_range_m) & (z <= cam.max_range_m)
        units = np.where(valid, np.rint(z / cam.depth_scale), 0.0)
        return np.clip(units, 0, 65535).astype(np.uint16)

    def _sigma(self, z: F32) -> F32:
        n = self.config.noise
        out: F32 = (n.depth_sigma_a_m + n.depth_sigma_b_per_m * z * z).astype(np.float32)
        return out

    def _make_banks(self) -> None:
        cfg, n = self.config, self.config.noise
        h, w = self.intr.height, self.intr.width
        rng = np.random.default_rng([cfg.seed, 1])
        # Depth noise in depth units, so a frame needs one multiply-add per pixel.
        self.gauss = rng.standard_normal((h + _PAD, w + _PAD), dtype=np.float32)
        self.uniform = rng.random((h + _PAD, w + _PAD), dtype=np.float32)
        self.cnoise = rng.standard_normal((h + _PAD, w + _PAD, 3), dtype=np.float32)
        self.cnoise *= np.float32(n.color_sigma)
        z = self.static_z
        finite = np.isfinite(z)
        zf = np.where(finite, z, 0.0).astype(np.float32)
        edges = self._edges(zf)
        sigma = self._sigma(zf)
        self.depth_bank: list[U16] = []
        self.color_bank: list[U8] = []
        for _ in range(n.bank_size):
            noisy = zf + sigma * rng.standard_normal(zf.shape, dtype=np.float32)
            d = self._quantise(np.where(finite, noisy, np.inf).astype(np.float32))
            holes = (edges & (rng.random(zf.shape) < n.edge_hole_prob)) | (
                rng.random(zf.shape) < n.dropout_rate
            )
            d[holes] = 0
            self.depth_bank.append(d)
            c = (
                self.static_rgb
                + rng.standard_normal(self.static_rgb.shape, dtype=np.float32) * n.color_sigma
            )
            self.color_bank.append(np.clip(np.rint(c), 0, 255).astype(np.uint8))

    def _edges(self, z: F32) -> NDArray[np.bool_]:
        """Pixels next to a depth jump, where stereo matching fails (both sides)."""
        kernel = np.ones((3, 3), np.uint8)
        grad = cv2.morphologyEx(z, cv2.MORPH_GRADIENT, kernel)
        out: NDArray[np.bool_] = grad > self.config.noise.edge_threshold_m
        return out

    # --- a frame -------------------------------------------------------------------------

    def render(self, seq: int, people: Sequence[PersonPose]) -> RenderOutput:
        """Colour, depth and clean z of frame ``seq`` with these people in it."""
        cfg = self.config
        rng = np.random.default_rng([cfg.seed, 2, seq])
        k = int(rng.integers(len(self.depth_bank)))
        oy, ox = (int(v) for v in rng.integers(0, _PAD, 2))
        out = RenderOutput(self.color_bank[k].copy(), self.depth_bank[k].copy(), self.static_z)
        prims: list[Primitive] = []
        for person in people:
            prims += person_primitives(person, self.w2c)
        if prims:
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                self._draw(prims, out, ox, oy)
        return out

    def _draw(self, prims: list[Primitive], out: RenderOutput, ox: int, oy: int) -> None:
        intr, rays, light = self.intr, self.rays, self.light_cam
        lo, hi = _prim_boxes(prims)
        items = []
        for i, (p, rect) in enumerate(zip(prims, _rects(intr, lo, hi), strict=True)):
            if rect is None:
                continue
            a0, b0, a1, b1 = rect
            if float(lo[i, 2]) > float(self.static_z[b0:b1, a0:a1].max()):
                continue  # wholly behind the static scene (legs under the table)
            items.append((p, rect))
        if not items:
            return
        x0 = min(r[0] for _, r in items)
        y0 = min(r[1] for _, r in items)
        x1 = max(r[2] for _, r in items)
        y1 = max(r[3] for _, r in items)
        hh, ww = y1 - y0, x1 - x0
        zs = self.static_z[y0:y1, x0:x1]
        zreg = np.full((hh, ww), np.inf, dtype=np.float32)
        shade = np.zeros((hh, ww), dtype=np.float32)
        facing = np.zeros((hh, ww), dtype=np.float32)
        # One colour per member of every group: `ident` holds the member's row in `lut`.
        base = np.cumsum([0] + [len(p.a if isinstance(p, Capsule) else p.c) for p, _ in items])
        ident = np.full((hh, ww), int(base[-1]), dtype=np.int32)
        lut = np.zeros((int(base[-1]) + 1, 3), dtype=np.float32)
        for idx, (p, (a0, b0, a1, b1)) in enumerate(items):
            rs = (slice(b0 - y0, b1 - y0), slice(a0 - x0, a1 - x0))
            sl = (slice(b0, b1), slice(a0, a1))
            xyz = rays.xyz[:, b0:b1, a0:a1]
            if isinstance(p, Capsule):
                t, cos, view, which = _capsule_hit(xyz, rays.dl[sl], p, light)
            else:
                t, cos, view, which = _ellipsoid_hit(xyz, p, light)
            t *= rays.z[sl]
            closer = t < zreg[rs]
            np.copyto(zreg[rs], t, where=closer)
            np.copyto(shade[rs], cos, where=closer)
            np.copyto(facing[rs], view, where=closer)
            member = int(base[idx]) if which is None else which + int(base[idx])
            np.copyto(ident[rs], member, where=closer)
            lut[base[idx] : base[idx + 1]] = p.albedo * 255.0
        mask = zreg < zs
        if not mask.any():
            return
        zreg[~mask] = np.inf
        out.region, out.region_z = (x0, y0), zreg
        # Work on the people's pixels only, addressed by flat indices into image and banks.
        flat = np.flatnonzero(mask)
        ry_, rx_ = np.divmod(flat, ww)
        w, wb = self.intr.width, self.intr.width + _PAD
        img_idx = (ry_ + y0) * w + (rx_ + x0)
        bank_idx = (ry_ + oy) * wb + (rx_ + ox)
        # Colour: albedo x (ambient + diffuse cos) x silhouette falloff + sensor noise.
        lit = np.take(shade.reshape(-1), flat)
        np.clip(lit, 0.0, 1.0, out=lit)
        lit *= np.float32(DIFFUSE)
        lit += np.float32(AMBIENT)
        view = np.take(facing.reshape(-1), flat)
        np.clip(view, 0.0, 1.0, out=view)
        view *= np.float32(SILHOUETTE_FALLOFF)
        view += np.float32(1.0 - SILHOUETTE_FALLOFF)
        lit *= view
        rgb = np.take(lut, np.take(ident.reshape(-1), flat), axis=0)
        rgb *= lit[:, None]
        rgb += np.take(self.cnoise.reshape(-1, 3), bank_idx, axis=0)
        np.clip(rgb, 0.0, 255.0, out=rgb)
        out.color.reshape(-1, 3)[img_idx] = rgb.astype(np.uint8)
        # Depth: noise growing with z^2, quantised; holes at depth edges; random dropouts.
        n, cam = self.config.noise, self.config.camera
        zp = np.take(zreg.reshape(-1), flat)
        sig = zp * zp
        sig *= np.float32(n.depth_sigma_b_per_m)
        sig += np.float32(n.depth_sigma_a_m)
        sig *= np.take(self.gauss.reshape(-1), bank_idx)
        sig += zp
        sig *= self._units
        units = np.rint(sig).astype(np.uint16)
        units[(zp < cam.min_range_m) | (zp > cam.max_range_m)] = 0
        units[np.take(self.uniform.reshape(-1), bank_idx) > 1.0 - n.dropout_rate] = 0
        out.depth.reshape(-1)[img_idx] = units
        zc = np.where(mask, zreg, zs)
        zc[~np.isfinite(zc)] = 0.0
        kernel = np.ones((3, 3), np.uint8)
        edge = cv2.morphologyEx(zc, cv2.MORPH_GRADIENT, kernel) > n.edge_threshold_m
        edge &= cv2.dilate(mask.view(np.uint8), kernel).view(bool)
        edge &= self.uniform[oy : oy + hh, ox : ox + ww] < n.edge_hole_prob
        out.depth[y0:y1, x0:x1][edge] = 0
