"""Camera poses: validation and the frame conversions the loaders share.

Every loader ends with OpenCV camera-to-world matrices in the z-up CLR3D world (see
:mod:`clr3d_core.scene.structures`). The conversions used on the way, written once:

* OpenGL / Blender / nerfstudio / Habitat camera axes (x right, **y up, camera looks down -z**)
  to OpenCV axes (x right, y down, z forward): ``c2w_cv = c2w_gl @ diag(1, -1, -1, 1)``
  (:data:`GL_TO_CV`, its own inverse).
* A y-up world to the z-up world: ``(x, y, z) -> (x, -z, y)``, i.e. ``c2w_zup = Y_UP_TO_Z_UP @ c2w``
  (:data:`Y_UP_TO_Z_UP`, a proper rotation of +90 degrees about x).
* COLMAP's ``cam_from_world`` is already in OpenCV axes: ``c2w = inv(cam_from_world)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError

GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
"""(4, 4) right-multiplied onto an OpenGL camera-to-world to give OpenCV camera axes."""

Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0, 0.0],
                         [0.0, 0.0, -1.0, 0.0],
                         [0.0, 1.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0]])
"""(4, 4) left-multiplied onto a pose in a y-up world to express it in the z-up world."""

ROTATION_TOLERANCE = 1e-3
"""Largest accepted deviation of ``R.T @ R`` from the identity and of ``det R`` from 1."""


def validate_pose(matrix: np.ndarray, label: str, source) -> np.ndarray:
    """Check that ``matrix`` is a rigid camera-to-world transform and return it cleaned.

    Parameters
    ----------
    matrix : (4, 4) or (3, 4) float array.
    label : which pose, for messages ("frame 3").
    source : the file the pose came from (named in errors).

    Returns
    -------
    (4, 4) float64 : the pose with its rotation snapped to the nearest rotation matrix (removing
        rounding noise from text files) and last row exactly ``0 0 0 1``.

    Raises
    ------
    SceneError
        "frame N: pose is not rigid ..." when values are not finite, the last row is not
        ``0 0 0 1``, or the rotation is scaled, sheared or a reflection.
    """
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape == (3, 4):
        m = np.vstack([m, [0.0, 0.0, 0.0, 1.0]])
    if m.shape != (4, 4):
        raise SceneError(f"{label}: pose must be a 4x4 matrix, got shape {m.shape}", source)
    if not np.all(np.isfinite(m)):
        raise SceneError(f"{label}: pose is not rigid: it contains NaN or infinite values", source)
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
        raise SceneError(f"{label}: pose is not rigid: last row is {m[3].tolist()}, "
                         f"expected [0, 0, 0, 1]", source)
    R = m[:3, :3]
    gram_err = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if gram_err > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
        what = "a reflection (det < 0)" if det < 0 else "scaled or sheared"
        raise SceneError(f"{label}: pose is not rigid: the rotation is {what} "
                         f"(|R^T R - I| = {gram_err:.2g}, det R = {det:.4g})", source)
    u, _, vt = np.linalg.svd(R)
    out = np.eye(4)
    out[:3, :3] = u @ vt
    out[:3, 3] = m[:3, 3]
    return out


def quaternion_to_matrix(wxyz) -> np.ndarray:
    """(3, 3) rotation of a unit quaternion given as (w, x, y, z) (normalised first)."""
    q = np.asarray(wxyz, dtype=np.float64)
    norm = np.linalg.norm(q)
    if q.shape != (4,) or not np.isfinite(norm) or norm == 0:
        raise ValueError("quaternion must be 4 finite numbers, not all zero")
    w, x, y, z = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def y_up_to_z_up(c2w: np.ndarray) -> np.ndarray:
    """(4, 4) pose in a y-up world -> the same pose in the z-up world."""
    return Y_UP_TO_Z_UP @ c2w


def scale_translation(c2w: np.ndarray, scale: float) -> np.ndarray:
    """(4, 4) pose with its position multiplied by ``scale`` (source units -> metres)."""
    out = np.array(c2w, dtype=np.float64)
    out[:3, 3] *= scale
    return out
