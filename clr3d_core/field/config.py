"""The field's configuration and its named presets (the one place presets live)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import InputError
from ..options import option


@dataclass(frozen=True)
class FieldConfig:
    """How a voxel radiance field is built and fitted (DVGO-style, see :mod:`clr3d_core.field`)."""

    voxel_size: float = option(0.04, "final node spacing of the density/colour grids, metres")
    coarse_levels: int = option(0, "coarse-to-fine: start with voxels 2**levels larger and halve "
                                   "the spacing (progressive scaling) at the steps in upsample_at")
    upsample_at: tuple[int, ...] = option(
        (), "steps at which the grids are upsampled (one per level)")
    colour_mode: str = option(
        "rgb", "'rgb': a direct RGB grid; 'mlp': a low-dim feature grid decoded by a small MLP "
               "with the view direction (DVGO's fine stage)")
    colour_dim: int = option(12, "channels of the low-dim colour grid ('mlp' mode)")
    mlp_width: int = option(64, "hidden width of the colour MLP ('mlp' mode)")
    alpha_init: float = option(1e-2, "alpha of one voxel-length step at initialisation (DVGO's "
                                     "alpha_init, sets the softplus shift)")
    iterations: int = option(600, "photometric optimisation steps")
    rays_per_step: int = option(8192, "rays in each optimisation step")
    lr_density: float = option(0.1, "Adam learning rate of the density grid")
    lr_colour: float = option(0.1, "Adam learning rate of the colour grid")
    lr_mlp: float = option(1e-3, "Adam learning rate of the colour MLP")
    lr_decay: float = option(
        0.1, "learning-rate factor reached at the last step (exponential decay)")
    tv_weight: float = option(1e-5, "weight of the total-variation loss on density and colour")
    tv_every: int = option(4, "compute the total-variation loss every this many steps")
    depth_weight: float = option(
        0.05, "weight of the L1 loss on rendered depth (depth-guided only)")
    band: float = option(0.15, "half-width of the sampling band around the observed/extracted "
                               "surface, metres")
    band_samples: int = option(24, "samples per ray inside the surface band")
    step_ratio: float = option(0.5, "whole-ray marching step in voxels (RGB-only and fallback)")
    near: float = option(0.1, "near plane of whole-ray marching, metres")
    far: float = option(6.0, "far plane of whole-ray marching and of camera-frustum bounds, metres")
    fast_alpha_threshold: float = option(1e-4, "low-alpha skipping: samples whose rendering weight "
                                               "is below this skip the colour lookup")
    occupancy_threshold: float = option(1e-3, "a voxel is occupied when its one-voxel alpha "
                                              "exceeds this; empty space is skipped by marching")
    shrink_threshold: float = option(1e-3, "RGB-only progressive scaling: the finer grid covers "
                                           "the nodes whose one-voxel alpha exceeds this")
    shrink_at: tuple[int, ...] = option(
        (), "RGB-only: steps at which the grid is cropped, at the same spacing, to the box of "
            "the nodes whose one-voxel alpha exceeds shrink_threshold (the camera-frusta box "
            "is mostly empty, and every node costs the optimiser and the total variation)")
    occupancy_every: int = option(100, "refresh the occupancy mask every this many steps")
    init_truncation: float = option(0.12, "depth-guided init: truncation of the averaged projected "
                                          "signed distances, metres")
    init_max_frames: int = option(
        0, "depth-guided init: fuse at most this many training frames (evenly spread); 0 fuses "
           "all of them. Nodes no fused frame saw start solid, so a cap leaves house surfaces "
           "thick: 48 of 210 frames left half of a house's surface nodes unseen")
    bounds_margin: float = option(0.1, "margin added around the depth/camera bounds, metres")
    background: float = option(0.0, "grey level composited behind the last sample")
    checkpoint_every: int = option(200, "write a checkpoint every this many steps (and at the end)")
    seed: int = option(0, "random seed of ray sampling")

    def __post_init__(self) -> None:
        if self.colour_mode not in ("rgb", "mlp"):
            raise InputError(f"colour_mode must be 'rgb' or 'mlp', not {self.colour_mode!r}")
        if self.voxel_size <= 0 or self.iterations < 0 or self.rays_per_step < 1:
            raise InputError("voxel_size must be > 0, iterations >= 0, rays_per_step >= 1")
        if self.init_max_frames < 0:
            raise InputError("init_max_frames must be >= 0 (0: every training frame)")
        if len(self.upsample_at) != self.coarse_levels:
            raise InputError(f"upsample_at needs one step per coarse level ({self.coarse_levels}), "
                             f"got {self.upsample_at}")

    def replace(self, **changes) -> "FieldConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["upsample_at"] = list(self.upsample_at)
        d["shrink_at"] = list(self.shrink_at)
        return d

    @staticmethod
    def from_dict(d: dict) -> "FieldConfig":
        names = {f.name for f in dataclasses.fields(FieldConfig)}
        kwargs = {k: v for k, v in d.items() if k in names}
        for key in ("upsample_at", "shrink_at"):
            if key in kwargs:
                kwargs[key] = tuple(int(s) for s in kwargs[key])
        return FieldConfig(**kwargs)


# Named presets. Each is (depth-guided config, RGB-only config): the RGB-only path has no depth
# to initialise from, so it starts coarse, marches whole rays and needs many more steps. Its
# low-alpha skipping threshold starts below the initial sample weights (alpha_init * step):
# otherwise no sample would get a colour, and no gradient would reach either grid. Its
# occupancy threshold is above alpha_init: nodes no ray has made denser (outside the room,
# behind walls) and free space are skipped from the first refresh on (RGB-only fits start with
# every node occupied). The fast RGB-only fit's total-variation weight is 300 times the
# depth-guided one (1e-5): without depth, the fit explains its training views with fog in free
# space, which held-out views see from elsewhere (`clr3d bench fit ROOM --rgb-only --threads 2`,
# two generated rooms of 100 views at 256x256, seeds 0 and 1: held-out PSNR 23.95 -> 26.39 and
# 25.47 -> 25.70 dB from tv_weight 1e-4 to 3e-3, median depth error 0.64 -> 0.42 and 0.55 ->
# 0.37 m; at 1e-2 the first room gave 26.31 dB and no iso-surface to mesh).
PRESETS: dict[str, tuple[FieldConfig, FieldConfig]] = {
    "fast": (
        FieldConfig(voxel_size=0.04, iterations=500, rays_per_step=8192),
        FieldConfig(voxel_size=0.06, coarse_levels=1, upsample_at=(1000,), shrink_at=(150,),
                    colour_mode="rgb", occupancy_threshold=1e-3, alpha_init=1e-4,
                    fast_alpha_threshold=1e-7, far=4.0, iterations=2000,
                    rays_per_step=2048, tv_weight=3e-3, occupancy_every=100),
    ),
    "quality": (
        FieldConfig(voxel_size=0.025, iterations=2000, rays_per_step=8192, colour_mode="mlp"),
        FieldConfig(voxel_size=0.04, coarse_levels=1, upsample_at=(2000,), colour_mode="mlp",
                    occupancy_threshold=1e-5, alpha_init=1e-4, fast_alpha_threshold=1e-7,
                    far=4.0, iterations=8000,
                    rays_per_step=4096, tv_weight=1e-4, occupancy_every=250),
    ),
}


def preset(name: str, rgb_only: bool = False) -> FieldConfig:
    """The named preset ("fast" or "quality") for the depth-guided or the RGB-only path."""
    if name not in PRESETS:
        raise InputError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name][1 if rgb_only else 0]
