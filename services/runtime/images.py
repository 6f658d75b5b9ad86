"""Image payloads <-> numpy arrays. Sizes always come from the message, never assumed."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from schemas.camera import Image


class ImageError(ValueError):
    """An image payload that cannot be decoded; `kind` is what the services count."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


def color_array(image: Image) -> NDArray[np.uint8]:
    """RGB (H, W, 3) uint8 view or decoded copy of a colour image."""
    if image.encoding == "rgb8":
        return np.frombuffer(image.data, np.uint8).reshape(image.height, image.width, 3)
    if image.encoding == "bgr8":
        bgr = np.frombuffer(image.data, np.uint8).reshape(image.height, image.width, 3)
        return bgr[:, :, ::-1]
    if image.encoding == "mono8":
        mono = np.frombuffer(image.data, np.uint8).reshape(image.height, image.width)
        return np.repeat(mono[:, :, None], 3, axis=2)
    if image.encoding == "jpeg":
        decoded = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
        if decoded is None:
            raise ImageError("bad_jpeg", "colour JPEG does not decode")
        if decoded.shape[:2] != (image.height, image.width):
            raise ImageError(
                "size_mismatch",
                f"JPEG is {decoded.shape[1]}x{decoded.shape[0]}, header says "
                f"{image.width}x{image.height}",
            )
        return np.ascontiguousarray(decoded[:, :, ::-1])
    raise ImageError("bad_encoding", f"{image.encoding} is not a colour encoding")


def depth_array(image: Image) -> NDArray[np.uint16]:
    """(H, W) uint16 depth in device units (multiply by depth_scale for metres)."""
    if image.encoding != "z16":
        raise ImageError("bad_encoding", f"depth must be z16, got {image.encoding}")
    return np.frombuffer(image.data, "<u2").reshape(image.height, image.width)


def _view(array: NDArray[np.generic]) -> memoryview:
    """A read-only byte view of the array (copied only when not C-contiguous): the encoder
    copies it once, into the payload."""
    return np.ascontiguousarray(array).data.cast("B").toreadonly()


def rgb_image(array: NDArray[np.uint8]) -> Image:
    """An rgb8 image that shares the array's memory: do not write into the array while the
    message is in use (the camera encodes and publishes it at once)."""
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(f"expected (H, W, 3) uint8, got {array.shape} {array.dtype}")
    return Image(encoding="rgb8", width=array.shape[1], height=array.shape[0], data=_view(array))


def depth_image(array: NDArray[np.uint16]) -> Image:
    """A z16 image that shares the array's memory (little-endian arrays), as `rgb_image`."""
    if array.ndim != 2 or array.dtype != np.uint16:
        raise ValueError(f"expected (H, W) uint16, got {array.shape} {array.dtype}")
    return Image(
        encoding="z16",
        width=array.shape[1],
        height=array.shape[0],
        data=_view(array.astype("<u2", copy=False)),
    )


def encode_jpeg(rgb: NDArray[np.uint8], quality: int = 80) -> bytes:
    ok, buf = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return bytes(buf.tobytes())
