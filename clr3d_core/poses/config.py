"""The configuration of pose estimation (structure from motion) and its named presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import InputError
from ..options import option

MATCHERS = ("auto", "exhaustive", "sequential")
SCALE_SOURCES = ("auto", "depth", "camera-height", "scale", "none")


@dataclass(frozen=True)
class PosesConfig:
    """How poses are recovered from images alone (pycolmap SIFT + incremental mapping), turned
    to the z-up world and given metric scale (see :mod:`clr3d_core.poses`).

    The defaults are tuned for the project's synthetic renders (flat-shaded, little texture):
    a low SIFT peak threshold and a high edge threshold keep more keypoints, and the mapper
    accepts registrations with fewer inliers than COLMAP's defaults.
    """

    matcher: str = option("auto", "'exhaustive' (every pair; small sets), 'sequential' (neighbours "
                                  "in file-name order; long captures) or 'auto' (exhaustive up to "
                                  "exhaustive_max_images)")
    exhaustive_max_images: int = option(250, "'auto' matcher: exhaustive up to this many images")
    sequential_overlap: int = option(20, "sequential matcher: match each image with this many "
                                         "following ones (plus quadratic steps)")
    max_features: int = option(8192, "SIFT: most keypoints kept per image")
    peak_threshold: float = option(
        0.001, "SIFT: difference-of-Gaussian peak threshold (COLMAP's default 0.0067; lower finds "
               "more keypoints in flat images)")
    edge_threshold: float = option(40.0, "SIFT: edge-response threshold (COLMAP's default 10; "
                                         "higher keeps more corner-like points on object outlines)")
    first_octave: int | None = option(None, "SIFT: first octave of the scale space (-1 doubles the "
                                            "image, -2 quadruples it); None: -2 for images of at "
                                            "most 160 px, else -1 (on the 256 px generated rooms "
                                            "-2 is ~6x slower for about as many registrations)")
    upright: bool = option(False, "SIFT: upright descriptors (no orientation; more distinctive "
                                  "when the cameras do not roll)")
    domain_size_pooling: bool = option(False, "SIFT: domain-size pooling of descriptors (slower, "
                                              "sometimes more matches)")
    max_ratio: float = option(0.8, "matching: Lowe ratio test threshold")
    guided_matching: bool = option(
        False, "matching: after the first two-view geometry, match again guided by it (finds many "
               "more matches in flat images)")
    min_inliers: int = option(10, "two-view verification: fewest inlier matches for an image pair "
                                  "(COLMAP's default 15)")
    init_min_inliers: int = option(30, "mapper: fewest inliers of the initial image pair (COLMAP's "
                                       "default 100)")
    init_min_tri_angle: float = option(4.0, "mapper: smallest triangulation angle of the initial "
                                            "pair, degrees (COLMAP's default 16)")
    abs_pose_min_inliers: int = option(15, "mapper: fewest 2D-3D inliers to register an image "
                                          "(COLMAP's default 30)")
    min_tri_angle: float = option(0.5, "mapper: smallest triangulation angle of a kept point, "
                                       "degrees (COLMAP's default 1.5)")
    mapping_attempts: int = option(3, "mapper: runs while the best model has fewer than "
                                      "retry_below of the images (known intrinsics; each run after "
                                      "a model that disagrees with the depth maps is stricter)")
    focal_retry_factors: tuple[float, ...] = option((0.5, 0.8), "mapper: when the focal length is "
                                                    "unknown, retry with these focal guesses (in "
                                                    "units of the larger image side; 0.5 is a 90 "
                                                    "degree field of view)")
    ba_global_ratio: float = option(
        1.4, "mapper: run global bundle adjustment when the registered images or points have "
             "grown by this factor since the last one (COLMAP's default 1.1; 1.4 maps the 100-view "
             "rooms about twice as fast with the same final accuracy)")
    ba_global_max_iterations: int = option(30, "mapper: most solver iterations of one global "
                                               "bundle adjustment (COLMAP: unlimited)")
    ba_local_max_iterations: int = option(20, "mapper: most solver iterations of one local bundle "
                                              "adjustment (COLMAP: unlimited)")
    retry_below: float = option(
        0.5, "mapper: fraction of the images below which mapping is retried")
    max_mapping_seconds: float = option(
        120.0, "mapper: time budget of all mapping attempts together; mapping stops then and keeps "
               "what it registered (<= 0: no limit)")
    refine_intrinsics: str = option("auto", "'auto': refine focal length and radial distortion "
                                            "only when the intrinsics were guessed; 'yes'; 'no'")
    align_walls: bool = option(
        True, "turn the world about z so that the dominant wall directions lie along x and y "
              "(Manhattan alignment): object boxes, which are axis-aligned, then fit the objects "
              "as tightly as in a ground-truth frame (a 45 degree turn cost 16 points of question "
              "accuracy on a generated room)")
    scale_source: str = option("auto", "metric scale: 'auto' (depth if the folder has it, else "
                                       "camera_height if given, else scale if given, else none), "
                                       "'depth', 'camera-height', 'scale' or 'none'")
    camera_height: float | None = option(
        None, "prior: height of the cameras above the floor, metres (used when there is no depth)")
    scale: float | None = option(None, "metres per reconstruction unit, stated by the user")
    num_threads: int = option(-1, "threads of extraction, matching and mapping (-1: all cores)")
    seed: int = option(0, "random seed of COLMAP's RANSAC and mapper")

    def __post_init__(self) -> None:
        if self.matcher not in MATCHERS:
            raise InputError(f"matcher must be one of {', '.join(MATCHERS)}, not {self.matcher!r}")
        if self.scale_source not in SCALE_SOURCES:
            raise InputError(f"scale_source must be one of {', '.join(SCALE_SOURCES)}, not "
                             f"{self.scale_source!r}")
        if self.refine_intrinsics not in ("auto", "yes", "no"):
            raise InputError(f"refine_intrinsics must be auto, yes or no, not "
                             f"{self.refine_intrinsics!r}")
        if self.camera_height is not None and not self.camera_height > 0:
            raise InputError(f"camera height must be > 0 metres, got {self.camera_height}")
        if self.scale is not None and not self.scale > 0:
            raise InputError(f"scale must be > 0 metres per unit, got {self.scale}")
        if self.scale_source == "camera-height" and self.camera_height is None:
            raise InputError("scale source 'camera-height' needs a camera height (--camera-height)")
        if self.scale_source == "scale" and self.scale is None:
            raise InputError("scale source 'scale' needs a scale (--scale)")
        if min(self.max_features, self.min_inliers, self.init_min_inliers,
               self.abs_pose_min_inliers, self.sequential_overlap, self.mapping_attempts,
               self.ba_global_max_iterations, self.ba_local_max_iterations) < 1:
            raise InputError("feature and inlier counts and iteration limits must be >= 1")
        if not self.ba_global_ratio > 1.0:
            raise InputError(f"ba_global_ratio must be > 1, got {self.ba_global_ratio}")

    def replace(self, **changes) -> "PosesConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


PRESETS: dict[str, PosesConfig] = {
    "synthetic": PosesConfig(),
    "colmap-defaults": PosesConfig(peak_threshold=0.02 / 3, edge_threshold=10.0, min_inliers=15,
                                   init_min_inliers=100, init_min_tri_angle=16.0,
                                   abs_pose_min_inliers=30, min_tri_angle=1.5, max_ratio=0.8,
                                   guided_matching=False),
}
"""Named configurations: ``synthetic`` (the default, for flat renders) and ``colmap-defaults``
(COLMAP's own thresholds, for textured photos)."""


def preset(name: str, **changes) -> PosesConfig:
    """The named :data:`PRESETS` entry with ``changes`` applied."""
    if name not in PRESETS:
        raise InputError(f"unknown poses preset {name!r} (choose from {', '.join(PRESETS)})")
    return PRESETS[name].replace(**changes)
