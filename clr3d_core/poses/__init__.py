"""The poses stage: camera poses from images alone (pycolmap structure from motion), turned to
the z-up world with metric scale.

``estimate_poses(scene_root, cfg)`` is the job (see :mod:`.job` for what it writes);
``ensure_poses`` runs it only for an images-only folder. :mod:`.sfm` drives pycolmap,
:mod:`.align` holds Sim(3)/Umeyama and gravity alignment, :mod:`.scale` the metric scale.
"""

from .align import Sim3, umeyama
from .config import PRESETS, PosesConfig, preset
from .job import PosesResult, ensure_poses, estimate_poses
from .scale import MetricScale

__all__ = ["PRESETS", "MetricScale", "PosesConfig", "PosesResult", "Sim3", "ensure_poses",
           "estimate_poses", "preset", "umeyama"]
