"""A live Intel RealSense camera as a FrameSource, and the frame conversions playback shares.

pyrealsense2 is imported only inside functions (`import_pyrealsense2`), never when this module is
imported: the base install of deixis runs without it and without libusb.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from schemas.camera import CameraInfo, DistortionModel
from services.camera.sources.base import Capture, SourceError

log = logging.getLogger(__name__)

NOT_INSTALLED = "pyrealsense2 is not installed: pip install 'deixis[realsense]'"
NO_LIBUSB = "pyrealsense2 needs the system library libusb-1.0: apt-get install libusb-1.0-0"
NO_CAMERA_HINT = "connect one or use camera.source = synthetic"

#: How long one blocking wait lasts, so that `close()` from another thread is noticed quickly.
WAIT_SLICE_S = 0.1
#: Device frame stamps further than this from the host clock are not trusted.
MAX_CLOCK_SKEW_S = 5.0

_COLOR_CHANNELS = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False), "bgra8": (4, True)}


def import_pyrealsense2() -> Any:
    """Import pyrealsense2 or raise SourceError saying what to install."""
    try:
        import pyrealsense2 as rs
    except ModuleNotFoundError as exc:
        if exc.name is not None and exc.name.split(".")[0] == "pyrealsense2":
            raise SourceError(NOT_INSTALLED) from exc
        raise SourceError(f"pyrealsense2 cannot be loaded: {exc}") from exc
    except ImportError as exc:  # the wheel is there but its shared libraries are not
        if "libusb" in str(exc):
            raise SourceError(NO_LIBUSB) from exc
        raise SourceError(f"pyrealsense2 cannot be loaded: {exc}") from exc
    return rs


def distortion_model(rs_model: Any) -> DistortionModel:
    """Map an `rs.distortion` value to DistortionModel by name (the enum mirrors librealsense)."""
    name = str(getattr(rs_model, "name", rs_model)).rsplit(".", 1)[-1].lower()
    try:
        return DistortionModel(name)
    except ValueError:
        raise SourceError(f"unsupported RealSense distortion model {name!r}") from None


def camera_info_from_intrinsics(
    intr: Any, *, camera_id: str, depth_scale: float, fps: float, source: str
) -> CameraInfo:
    """CameraInfo from `rs.intrinsics` of the colour stream (depth is aligned to colour)."""
    coeffs = tuple(float(c) for c in intr.coeffs)
    if len(coeffs) != 5:
        raise SourceError(f"expected 5 distortion coefficients, got {len(coeffs)}")
    return CameraInfo(
        camera_id=camera_id,
        width=int(intr.width),
        height=int(intr.height),
        fx=float(intr.fx),
        fy=float(intr.fy),
        ppx=float(intr.ppx),
        ppy=float(intr.ppy),
        model=distortion_model(intr.model),
        coeffs=(coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4]),
        depth_scale=float(depth_scale),
        fps=float(fps),
        source=source,
        stamp=time.time(),
    )


def check_color_format(rs: Any, profile: Any) -> None:
    """Reject colour formats `FrameConverter` cannot turn into RGB, naming the format."""
    name = _format_name(rs, profile.format())
    if name not in _COLOR_CHANNELS:
        raise SourceError(
            f"colour stream format {name} is not supported (use {', '.join(_COLOR_CHANNELS)})"
        )


def needs_align(depth_profile: Any, color_profile: Any) -> bool:
    """False when depth is already registered to colour (same intrinsics, identity extrinsics).

    `rs.align` is not an identity in that case (on a 160x120 test recording about 5 % of the
    depth pixels changed), so skipping it keeps recordings made by `write_recording` exact.
    """
    di = depth_profile.as_video_stream_profile().get_intrinsics()
    ci = color_profile.as_video_stream_profile().get_intrinsics()
    same = (di.width, di.height, str(di.model)) == (ci.width, ci.height, str(ci.model)) and bool(
        np.allclose(
            [di.fx, di.fy, di.ppx, di.ppy, *di.coeffs],
            [ci.fx, ci.fy, ci.ppx, ci.ppy, *ci.coeffs],
            rtol=0.0,
            atol=1e-6,
        )
    )
    if not same:
        return True
    try:
        ext = depth_profile.get_extrinsics_to(color_profile)
    except RuntimeError:
        return True
    identity = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    return not np.allclose([*ext.rotation, *ext.translation], identity, rtol=0.0, atol=1e-6)


class FrameConverter:
    """Turns pipeline framesets into Captures, shared by the live camera and playback.

    A pipeline's `wait_for_frames` refills a frameset with the last frame of a stream that has no
    new frame, so a colour frame can come with an older depth frame. Colour, depth and everything
    computed from them must come from one exposure, so a set is delivered only when both frames
    are new (a different buffer from the last delivered one, which is held so its buffer cannot be
    reused) and their timestamps agree within half a frame period.
    """

    def __init__(
        self,
        rs: Any,
        *,
        has_depth: bool,
        align: bool,
        fps: float,
        stamp: Callable[[Any], float],
    ) -> None:
        self._rs = rs
        self._has_depth = has_depth
        self._align = rs.align(rs.stream.color) if (has_depth and align) else None
        self._tolerance_ms = 500.0 / fps
        self._stamp = stamp
        self._last: tuple[Any, Any] | None = None

    def convert(self, frames: Any) -> Capture | None:
        """The Capture of a frameset, or None when it repeats a frame or mixes two exposures."""
        rs = self._rs
        color = frames.get_color_frame()
        if not color:
            return None
        depth = frames.get_depth_frame() if self._has_depth else None
        if self._has_depth and not depth:
            return None
        if self._last is not None and (
            _buffer(color) == _buffer(self._last[0])
            or (depth is not None and _buffer(depth) == _buffer(self._last[1]))
        ):
            return None
        if (
            depth is not None
            and color.get_frame_timestamp_domain() == depth.get_frame_timestamp_domain()
            and abs(color.get_timestamp() - depth.get_timestamp()) > self._tolerance_ms
        ):
            return None
        self._last = (color, depth)
        rgb = color_to_rgb(rs, color)
        depth_array: NDArray[np.uint16] | None = None
        if depth is not None:
            if self._align is not None:
                depth = self._align.process(frames).get_depth_frame()
            depth_array = depth_to_array(depth)
        return Capture(
            color=rgb,
            depth=depth_array,
            stamp=self._stamp(color),
            extra={
                "frame_number": int(color.get_frame_number()),
                "device_stamp_ms": float(color.get_timestamp()),
            },
        )


def color_to_rgb(rs: Any, frame: Any) -> NDArray[np.uint8]:
    """Copy a colour frame out of librealsense's buffer pool as contiguous RGB."""
    channels, swap = _COLOR_CHANNELS[_format_name(rs, frame.get_profile().format())]
    pixels = _pixels(frame, np.dtype(np.uint8), channels)[..., :3]
    if swap:
        pixels = pixels[..., ::-1]
    return np.ascontiguousarray(pixels, dtype=np.uint8)


def depth_to_array(frame: Any) -> NDArray[np.uint16]:
    """Copy a z16 depth frame out of librealsense's buffer pool."""
    return np.array(_pixels(frame, np.dtype(np.uint16), 1)[..., 0], dtype=np.uint16, copy=True)


def _pixels(frame: Any, dtype: np.dtype[Any], channels: int) -> NDArray[Any]:
    """A (H, W, channels) view of a frame's buffer that honours its row stride."""
    height, width = frame.get_height(), frame.get_width()
    stride = frame.get_stride_in_bytes()
    raw = np.frombuffer(memoryview(frame.get_data()).cast("B"), dtype=np.uint8)
    rows = raw[: height * stride].reshape(height, stride)[:, : width * channels * dtype.itemsize]
    return rows.view(dtype).reshape(height, width, channels)


def host_stamp(rs: Any, frame: Any) -> float:
    """Unix epoch seconds of a frame: its own stamp when the device clock is the host's."""
    now = time.time()
    domain = frame.get_frame_timestamp_domain()
    if domain in (rs.timestamp_domain.global_time, rs.timestamp_domain.system_time):
        stamp = float(frame.get_timestamp()) / 1000.0
        if abs(stamp - now) <= MAX_CLOCK_SKEW_S:
            return stamp
    return now


def _format_name(rs: Any, fmt: Any) -> str:
    return str(getattr(fmt, "name", fmt)).rsplit(".", 1)[-1]


def _buffer(frame: Any) -> int:
    """Address of a frame's pixels: equal addresses while both are held mean the same frame."""
    return int(np.asanyarray(frame.get_data()).__array_interface__["data"][0])


class RealSenseSource:
    """A live RealSense camera: colour rgb8 + depth z16, depth aligned to colour.

    An unplugged camera does not end the stream: `read()` keeps blocking while it reconnects with
    exponential backoff, so the service recovers by itself when the cable comes back.
    """

    paced = True

    def __init__(
        self,
        width: int,
        height: int,
        fps: float,
        serial: str | None,
        camera_id: str,
        reconnect_initial_s: float,
        reconnect_max_s: float,
    ) -> None:
        if reconnect_initial_s <= 0 or reconnect_max_s < reconnect_initial_s:
            raise ValueError("need 0 < reconnect_initial_s <= reconnect_max_s")
        self.width, self.height, self.fps = width, height, fps
        self.serial = serial
        self.camera_id = camera_id
        self.reconnect_initial_s = reconnect_initial_s
        self.reconnect_max_s = reconnect_max_s
        self.info: CameraInfo | None = None
        self._rs: Any = None
        self._pipeline: Any = None
        self._converter: FrameConverter | None = None
        self._lock = threading.Lock()
        self._closed = threading.Event()
        #: No frame for this long means the camera is gone (a frame period is at most 1/fps).
        self.frame_timeout_s = max(2.0, 5.0 / fps)

    def open(self) -> CameraInfo:
        """Start streaming from the camera, or raise SourceError naming what was looked for."""
        self._rs = import_pyrealsense2()
        self._closed.clear()
        serial = self._find_device()
        with self._lock:
            self.info = self._start(serial)
        self.serial = serial
        log.info(
            "RealSense %s streaming %dx%d at %g fps", serial, self.width, self.height, self.fps
        )
        return self.info

    def read(self) -> Capture:
        """The next aligned capture; blocks (reconnecting) while the camera is unplugged."""
        if self._rs is None:
            raise SourceError("RealSenseSource.read() before open()")
        waited = 0.0
        while True:
            if self._closed.is_set():
                raise SourceError("RealSense source is closed")
            try:
                with self._lock:
                    if self._pipeline is None or self._converter is None:
                        raise RuntimeError("pipeline is not running")
                    got, frames = self._pipeline.try_wait_for_frames(int(WAIT_SLICE_S * 1000))
                    capture = self._converter.convert(frames) if got else None
            except RuntimeError as exc:
                if self._closed.is_set():
                    raise SourceError("RealSense source is closed") from exc
                self._reconnect(f"camera error: {exc}")
                waited = 0.0
                continue
            if capture is not None:
                return capture
            waited = 0.0 if got else waited + WAIT_SLICE_S
            if waited >= self.frame_timeout_s:
                self._reconnect(f"no frame for {waited:.1f} s")
                waited = 0.0

    def workspace(self) -> None:
        """A real camera knows no table: a calibrator publishes it."""
        return None

    def close(self) -> None:
        """Stop streaming; a `read()` blocked in another thread raises SourceError."""
        self._closed.set()
        with self._lock:
            self._stop()

    def _find_device(self) -> str:
        rs = self._rs
        found: list[tuple[str, str]] = []
        for dev in rs.context().query_devices():
            found.append(
                (dev.get_info(rs.camera_info.name), dev.get_info(rs.camera_info.serial_number))
            )
        for _name, serial in found:
            if self.serial is None or serial == self.serial:
                return serial
        wanted = "any camera" if self.serial is None else f"serial {self.serial}"
        listed = ", ".join(f"{name} (serial {serial})" for name, serial in found) or "none"
        raise SourceError(
            f"no RealSense camera found (looked for {wanted}; devices found: {listed}): "
            f"{NO_CAMERA_HINT}"
        )

    def _start(self, serial: str) -> CameraInfo:
        rs = self._rs
        fps = round(self.fps)
        config = rs.config()
        config.enable_device(serial)
        config.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, fps)
        config.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise SourceError(
                f"RealSense {serial} cannot stream colour rgb8 + depth z16 at "
                f"{self.width}x{self.height}, {fps} fps: {exc}"
            ) from exc
        try:
            color = profile.get_stream(rs.stream.color)
            depth = profile.get_stream(rs.stream.depth)
            depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
            info = camera_info_from_intrinsics(
                color.as_video_stream_profile().get_intrinsics(),
                camera_id=self.camera_id,
                depth_scale=depth_scale,
                fps=color.fps(),
                source=f"realsense:{serial}",
            )
            self._converter = FrameConverter(
                rs,
                has_depth=True,
                align=needs_align(depth, color),
                fps=min(color.fps(), depth.fps()),
                stamp=lambda frame: host_stamp(rs, frame),
            )
        except BaseException as exc:
            pipeline.stop()
            if isinstance(exc, RuntimeError):  # the device went away while starting
                raise SourceError(f"RealSense {serial} failed while starting: {exc}") from exc
            raise
        self._pipeline = pipeline
        return info

    def _stop(self) -> None:
        pipeline, self._pipeline = self._pipeline, None
        if pipeline is not None:
            try:
                pipeline.stop()
            except RuntimeError as exc:  # already stopped by an unplug
                log.debug("pipeline.stop(): %s", exc)

    def _reconnect(self, reason: str) -> None:
        """Restart the pipeline until the camera is back, waiting ever longer between attempts."""
        serial = self.serial
        assert serial is not None
        with self._lock:
            self._stop()
        delay = self.reconnect_initial_s
        attempt = 0
        log.warning("RealSense %s lost (%s); reconnecting", serial, reason)
        while True:
            if self._closed.wait(delay):
                raise SourceError("RealSense source is closed")
            attempt += 1
            log.warning("RealSense %s: reconnect attempt %d", serial, attempt)
            try:
                with self._lock:
                    if self._closed.is_set():
                        raise SourceError("RealSense source is closed")
                    info = self._start(serial)
            except SourceError as exc:
                if self._closed.is_set():
                    raise
                log.warning("RealSense %s: attempt %d failed: %s", serial, attempt, exc)
                delay = min(delay * 2.0, self.reconnect_max_s)
                continue
            if self.info is not None and info.model_dump(exclude={"stamp"}) != self.info.model_dump(
                exclude={"stamp"}
            ):
                log.warning("RealSense %s came back with different intrinsics", serial)
            self.info = info
            log.info("RealSense %s reconnected after %d attempt(s)", serial, attempt)
            return
