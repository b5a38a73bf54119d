"""Reading a frame's colour, depth and instance images, and the 16-bit PNG codecs.

Formats (see :mod:`clr3d_core.scene.structures` for the array conventions):

* colour: any PIL-readable image (PNG, JPEG), returned as (H, W, 3) uint8 RGB (alpha dropped,
  grey expanded).
* depth: a 16-bit grey PNG in **millimetres** (0 = invalid), or a ``.npy`` float array in
  **metres** (read with ``allow_pickle=False``; NaN, inf and negative values become 0 = unknown).
  Depth is along the camera z axis.
* semantic: a 16-bit (or 8-bit) grey PNG of instance ids (0 = none), or a ``.npy`` integer array.

Every reader raises :class:`~clr3d_core.errors.SceneError` naming the file for a missing,
unreadable or corrupt file or a size that differs from the frame's intrinsics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .structures import Frame

DEPTH_PNG_SCALE = 1000.0
"""Depth PNG units per metre (millimetres)."""

MAX_DEPTH_PNG_M = 65.535
"""Largest depth a 16-bit millimetre PNG holds."""


# ---------------------------------------------------------------------------------------------
# codecs


def depth_to_png16(depth_m: np.ndarray) -> np.ndarray:
    """Encode depth for a 16-bit PNG.

    depth_m : (H, W) float metres; non-finite or <= 0 means unknown.
    Returns (H, W) uint16 millimetres, 0 where unknown; depths beyond 65.535 m are clipped.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {d.shape}")
    valid = np.isfinite(d) & (d > 0)
    mm = np.where(valid, np.rint(np.clip(np.nan_to_num(d), 0.0, MAX_DEPTH_PNG_M) * DEPTH_PNG_SCALE),
                  0)
    # A valid depth that rounds to 0 mm would read back as "unknown": keep it at 1 mm.
    mm = np.where(valid & (mm == 0), 1, mm)
    return mm.astype(np.uint16)


def png16_to_depth(mm: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres -> (H, W) float32 metres (0 stays 0 = unknown)."""
    return (np.asarray(mm, dtype=np.float32) / np.float32(DEPTH_PNG_SCALE)).astype(np.float32)


def ids_to_png16(ids: np.ndarray) -> np.ndarray:
    """(H, W) integer instance ids -> (H, W) uint16 for a 16-bit PNG (ids must be 0..65535)."""
    a = np.asarray(ids)
    if a.ndim != 2 or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"ids must be a (H, W) integer array, got {a.dtype} {a.shape}")
    if a.size and (a.min() < 0 or a.max() > 65535):
        raise ValueError(f"ids must lie in 0..65535 for a 16-bit PNG, got {a.min()}..{a.max()}")
    return a.astype(np.uint16)


# ---------------------------------------------------------------------------------------------
# header-only checks (fast: used when a scene is loaded with check_images=True)


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image from its header; SceneError if missing or not an image."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return int(im.width), int(im.height)
    except FileNotFoundError:
        raise SceneError("image file not found", path) from None
    except UnidentifiedImageError:
        raise SceneError("not a readable image (unknown or corrupt format)", path) from None
    except OSError as exc:
        raise SceneError(f"cannot read image: {exc}", path) from None


def verify_image(path: Path) -> tuple[int, int]:
    """Check an image file's integrity without decoding it fully; return (width, height).

    PIL's ``verify`` walks the PNG chunks and their checksums, which catches garbage bytes and
    truncated files. (JPEG data is only fully checked when decoded.)
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            size = int(im.width), int(im.height)
            im.verify()
            return size
    except FileNotFoundError:
        raise SceneError("image file not found", path) from None
    except UnidentifiedImageError:
        raise SceneError("not a readable image (unknown or corrupt format)", path) from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise SceneError(f"corrupt or truncated image: {exc}", path) from None


def array_shape(path: Path) -> tuple[int, ...]:
    """Shape of a ``.npy`` array from its header (no data read, no unpickling)."""
    try:
        with open(path, "rb") as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(f)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    except FileNotFoundError:
        raise SceneError("file not found", path) from None
    except (OSError, ValueError) as exc:
        raise SceneError(f"not a readable .npy file: {exc}", path) from None
    if dtype.hasobject:
        raise SceneError("holds Python objects; only numeric .npy arrays are accepted", path)
    return tuple(shape)


def map_shape(path: Path) -> tuple[int, int]:
    """(height, width) of a depth or id map (.npy or image) from its header."""
    if path.suffix.lower() == ".npy":
        shape = array_shape(path)
        if len(shape) == 3 and shape[2] == 1:
            shape = shape[:2]
        if len(shape) != 2:
            raise SceneError(f"must be a (H, W) array, got shape {shape}", path)
        return int(shape[0]), int(shape[1])
    w, h = verify_image(path)
    return h, w


def check_frame_files(frame: Frame, contents: bool = True) -> None:
    """Check that a frame's files exist and, with ``contents``, that they are intact and sized.

    Sizes are checked against ``frame.intrinsics`` (width x height); depth and semantic maps must
    have the image's resolution.
    """
    k = frame.intrinsics
    for label, path in (("image", frame.image_path), ("depth map", frame.depth_path),
                        ("semantic map", frame.semantic_path)):
        if path is not None and not path.is_file():
            raise SceneError(f"frame {frame.index}: {label} file not found", path)
    if not contents:
        return
    w, h = verify_image(frame.image_path)
    if (w, h) != (k.width, k.height):
        raise SceneError(f"frame {frame.index}: image is {w}x{h} but the intrinsics say "
                         f"{k.width}x{k.height}", frame.image_path)
    for label, path in (("depth map", frame.depth_path), ("semantic map", frame.semantic_path)):
        if path is not None:
            hh, ww = map_shape(path)
            if (ww, hh) != (k.width, k.height):
                raise SceneError(f"frame {frame.index}: {label} is {ww}x{hh} but the image is "
                                 f"{k.width}x{k.height}", path)


# ---------------------------------------------------------------------------------------------
# full readers


def _read_pil(path: Path):
    """The decoded PIL image at ``path`` (a detached copy; the file is closed)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            return im.copy()
    except FileNotFoundError:
        raise SceneError("file not found", path) from None
    except UnidentifiedImageError:
        raise SceneError("not a readable image (unknown or corrupt format)", path) from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise SceneError(f"corrupt or truncated image: {exc}", path) from None


def _check_size(arr: np.ndarray, frame: Frame, path: Path, label: str) -> np.ndarray:
    k = frame.intrinsics
    if arr.shape[:2] != (k.height, k.width):
        raise SceneError(f"frame {frame.index}: {label} is {arr.shape[1]}x{arr.shape[0]} but the "
                         f"intrinsics say {k.width}x{k.height}", path)
    return arr


def _read_npy(path: Path) -> np.ndarray:
    try:
        return np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise SceneError("file not found", path) from None
    except (OSError, ValueError, EOFError) as exc:
        raise SceneError(f"not a readable .npy array: {exc}", path) from None


def read_image(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB of the image at ``path`` (no size check)."""
    im = _read_pil(path)
    if im.mode not in ("RGB", "L", "RGBA", "P", "LA", "I;16", "I", "CMYK", "YCbCr"):
        raise SceneError(f"unsupported image mode {im.mode}", path)
    if im.mode in ("I;16", "I"):
        arr = np.asarray(im, dtype=np.float64)
        arr = np.clip(arr / max(float(arr.max()), 1.0) * 255.0, 0, 255).astype(np.uint8)
        return np.repeat(arr[..., None], 3, axis=2)
    return np.asarray(im.convert("RGB"), dtype=np.uint8)


def load_image(frame: Frame) -> np.ndarray:
    """(H, W, 3) uint8 RGB colour image of ``frame``; SceneError naming the file on failure."""
    return _check_size(read_image(frame.image_path), frame, frame.image_path, "image")


def read_depth(path: Path) -> np.ndarray:
    """(H, W) float32 metres from a millimetre PNG or a metre ``.npy`` (0 = unknown)."""
    if path.suffix.lower() == ".npy":
        arr = _read_npy(path)
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[..., 0]
        if arr.ndim != 2 or not (np.issubdtype(arr.dtype, np.floating)
                                 or np.issubdtype(arr.dtype, np.integer)):
            raise SceneError(f"depth must be a (H, W) float array in metres, got {arr.dtype} "
                             f"{arr.shape}", path)
        d = arr.astype(np.float32)
        d[~np.isfinite(d) | (d < 0)] = 0.0
        return d
    im = _read_pil(path)
    arr = np.asarray(im)
    if arr.ndim != 2 or arr.dtype.kind not in "ui":
        raise SceneError(f"depth PNG must be single-channel 16-bit millimetres, got mode "
                         f"{im.mode}", path)
    return png16_to_depth(np.clip(arr, 0, 65535))


def load_depth(frame: Frame) -> np.ndarray:
    """(H, W) float32 depth in metres along the camera z axis, 0 where unknown.

    Raises SceneError if the frame has no depth, or the file is unreadable or mis-sized.
    """
    if frame.depth_path is None:
        raise SceneError(f"frame {frame.index} has no depth map", frame.image_path)
    return _check_size(read_depth(frame.depth_path), frame, frame.depth_path, "depth map")


def read_semantic(path: Path) -> np.ndarray:
    """(H, W) int32 instance ids from a grey PNG or an integer ``.npy``."""
    if path.suffix.lower() == ".npy":
        arr = _read_npy(path)
        if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.integer):
            raise SceneError(f"semantic map must be a (H, W) integer array, got {arr.dtype} "
                             f"{arr.shape}", path)
        return arr.astype(np.int32)
    im = _read_pil(path)
    arr = np.asarray(im)
    if arr.ndim != 2 or arr.dtype.kind not in "ui":
        raise SceneError(f"semantic PNG must be single-channel (8/16-bit ids), got mode "
                         f"{im.mode}", path)
    return arr.astype(np.int32)


def load_semantic(frame: Frame) -> np.ndarray:
    """(H, W) int32 instance ids of ``frame`` (0 = no instance)."""
    if frame.semantic_path is None:
        raise SceneError(f"frame {frame.index} has no semantic map", frame.image_path)
    return _check_size(read_semantic(frame.semantic_path), frame, frame.semantic_path,
                       "semantic map")
