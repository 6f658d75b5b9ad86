"""Geometry of the simulated cell: frames, intrinsics, corners, targets, projection."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from services.sim.scene import (
    board_corners_camera,
    camera_to_world,
    intrinsics_for,
    pixel_rays,
    plane_camera,
    project,
    ray_plane_hit,
    targets_camera,
    targets_workplane,
    transform,
    world_to_camera,
)
from settings.sim import CameraConfig, ScriptConfig, ScriptStep, SimConfig


def test_default_config_is_valid_and_strict() -> None:
    cfg = SimConfig()
    assert cfg.seed == 0
    assert [f"T{i}" for i in range(1, 11)] == list(cfg.board.targets)
    assert len(cfg.script.steps) == 20 and cfg.script.loop
    assert {o.group for o in cfg.objects} == {"small_bolt", "big_bolt", "screwdriver"}
    with pytest.raises(ValidationError):
        SimConfig.model_validate({"sed": 1})
    with pytest.raises(ValidationError):
        SimConfig(script=ScriptConfig(steps=[ScriptStep(target="T99")]))


def test_world_camera_transforms_are_inverse_rigid() -> None:
    cfg = SimConfig()
    m, inv = world_to_camera(cfg), camera_to_world(cfg)
    assert np.allclose(m @ inv, np.eye(4), atol=1e-12)
    r = m[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and np.linalg.det(r) > 0
    # The camera sits at its configured position.
    assert np.allclose(transform(m, np.array(cfg.camera.position)), 0.0, atol=1e-12)


def test_corners_in_view_in_reference_order() -> None:
    cfg = SimConfig()
    intr = intrinsics_for(cfg, 640, 480)
    uv = project(intr, board_corners_camera(cfg))
    assert np.all((uv[:, 0] > 0) & (uv[:, 0] < 639) & (uv[:, 1] > 0) & (uv[:, 1] < 479))
    ll, ul, ur, lr = uv
    # Marker 100 lower-left, 101 upper-left, 102 upper-right, 103 lower-right (image v down).
    assert ll[0] < lr[0] and ul[0] < ur[0]
    assert ll[1] > ul[1] and lr[1] > ur[1]
    assert ll[0] < ur[0] and ul[0] < lr[0]
    # Working distance to the board: about 1.0-1.8 m (D415-like).
    centre = board_corners_camera(cfg).mean(axis=0)
    assert 1.0 <= float(np.linalg.norm(centre)) <= 1.8


def test_plane_normal_faces_camera_and_contains_board() -> None:
    cfg = SimConfig()
    n, d = plane_camera(cfg)
    assert abs(float(np.linalg.norm(n)) - 1.0) < 1e-12
    assert d > 0  # camera (origin) on the side the normal points to
    for p in list(board_corners_camera(cfg)) + list(targets_camera(cfg).values()):
        assert abs(float(n @ p) + d) < 1e-9
    # Reference construction: n = (c1 - c2) x (c3 - c2) also faces the camera.
    c = board_corners_camera(cfg)
    ref = np.cross(c[1] - c[2], c[3] - c[2])
    assert float(ref @ n) > 0


def test_targets_spread_over_board() -> None:
    cfg = SimConfig()
    pts = np.array(list(targets_workplane(cfg).values()))
    assert pts.shape == (10, 3) and np.all(pts[:, 2] == 0)
    assert np.all((pts[:, 0] > 0.06) & (pts[:, 0] < 0.74) & (pts[:, 1] > 0.06) & (pts[:, 1] < 0.54))
    assert np.ptp(pts[:, 0]) > 0.5 and np.ptp(pts[:, 1]) > 0.3


def test_intrinsics_scale_and_centre() -> None:
    cfg = SimConfig()
    a = intrinsics_for(cfg, 640, 480)
    assert (a.fx, a.fy, a.ppx, a.ppy) == (cfg.camera.fx, cfg.camera.fy, 319.5, 239.5)
    b = intrinsics_for(cfg, 1280, 720)  # 16:9 keeps the 640x480 view: scale by min ratio
    assert b.fx == pytest.approx(1.5 * a.fx) and b.ppx == 639.5
    with pytest.raises(ValueError):
        intrinsics_for(cfg, 0, 480)


@settings(max_examples=40, deadline=None)
@given(
    u=st.floats(0, 639),
    v=st.floats(0, 479),
    k1=st.floats(-0.1, 0.1),
    model=st.sampled_from(["none", "brown_conrady", "modified_brown_conrady"]),
)
def test_pixel_rays_reproject_to_their_pixel(u: float, v: float, k1: float, model: str) -> None:
    cam = CameraConfig(distortion_model=model, distortion_coeffs=(k1, 0.01, 0.001, -0.001, 0.0))
    cfg = SimConfig(camera=cam)
    intr = intrinsics_for(cfg, 64, 48)
    rays = pixel_rays(intr)
    ui, vi = int(u / 10), int(v / 10)
    uv = project(intr, rays[vi, ui].astype(np.float64))
    assert np.allclose(uv, [ui, vi], atol=1e-3)


def test_ray_plane_hit_rejects_backward_and_parallel() -> None:
    n, d = np.array([0.0, 0.0, 1.0]), 0.0
    hit = ray_plane_hit(np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.0, 0.5]), n, d)
    assert hit is not None and np.allclose(hit, [0.2, 0.0, 0.0])
    assert ray_plane_hit(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 2.0]), n, d) is None
    assert ray_plane_hit(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0]), n, d) is None
