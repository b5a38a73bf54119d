"""The voxel radiance field (DVGO-style density + colour grids), fitted to posed frames.

Modules: :mod:`.grid` (grid geometry, conventions, fused trilinear lookup), :mod:`.config`
(``FieldConfig`` and the presets), :mod:`.frames` (in-memory frames, rays, bounds), :mod:`.model`
(the field), :mod:`.render` (samplers and compositing), :mod:`.views` (whole cameras),
:mod:`.depth_init`, :mod:`.fit`, :mod:`.checkpoint`, :mod:`.mesh`, :mod:`.seen` (where the
frames saw a surface, to keep only those parts of the mesh), :mod:`.evaluate`,
:mod:`.scene_field` (a scene folder's field: its checkpoint, or a fit saved as one),
:mod:`.density_volume` (a frozen field's density for fast lookups without gradients).

torch and open3d are imported inside the functions that need them.
"""

from .checkpoint import checkpoint_path, load_checkpoint, save_checkpoint
from .config import PRESETS, FieldConfig, preset
from .fit import FieldResult, fit
from .frames import FrameData, Split, frame_data_from_scene, split_frames
from .grid import GridGeometry
from .mesh import extract_mesh
from .seen import seen_surface_mask
from .views import CameraImages, SurfaceGuide, render_camera

__all__ = [
    "CameraImages", "FieldConfig", "FieldResult", "FrameData", "GridGeometry", "PRESETS",
    "Split", "SurfaceGuide", "checkpoint_path", "extract_mesh", "fit", "frame_data_from_scene",
    "load_checkpoint", "preset", "render_camera", "save_checkpoint", "seen_surface_mask",
    "split_frames",
]
