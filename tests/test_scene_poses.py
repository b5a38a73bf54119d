"""Pose validation and the shared frame conversions."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import SceneError
from clr3d_core.scene.poses import (GL_TO_CV, Y_UP_TO_Z_UP, quaternion_to_matrix,
                                    validate_pose)


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_rigid_pose_passes_and_is_cleaned():
    m = np.eye(4)
    m[:3, :3] = np.round(rot_z(0.3), 6)  # rounding noise, as in text files
    m[:3, 3] = (1, 2, 3)
    out = validate_pose(m, "frame 0", "t.json")
    assert np.allclose(out[:3, :3].T @ out[:3, :3], np.eye(3), atol=1e-12)
    assert np.allclose(out, m, atol=1e-5)
    assert validate_pose(m[:3], "frame 0", "t.json").shape == (4, 4)


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.__setitem__((0, 3), np.nan), "NaN"),
    (lambda m: m.__setitem__((slice(0, 3), slice(0, 3)), 2 * np.eye(3)), "scaled or sheared"),
    (lambda m: m.__setitem__((0, 1), 0.3), "scaled or sheared"),
    (lambda m: m.__setitem__((2, 2), -1.0), "reflection"),
    (lambda m: m.__setitem__((3, 0), 0.5), "last row"),
])
def test_non_rigid_poses_are_refused(edit, message):
    m = np.eye(4)
    edit(m)
    with pytest.raises(SceneError, match=f"frame 4: pose is not rigid.*{message}") as err:
        validate_pose(m, "frame 4", "poses.json")
    assert "poses.json" in str(err.value)


def test_conversions_are_proper_rotations():
    for m in (GL_TO_CV, Y_UP_TO_Z_UP):
        assert np.isclose(np.linalg.det(m[:3, :3]), 1.0)
    # y-up world up (0, 1, 0) becomes z-up world up (0, 0, 1).
    assert np.allclose(Y_UP_TO_Z_UP[:3, :3] @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(quaternion_to_matrix([np.cos(0.15), 0, 0, np.sin(0.15)]), rot_z(0.3))
