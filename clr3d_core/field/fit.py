"""Fitting a radiance field to posed frames: depth-guided or RGB-only.

* **Depth-guided** (when the frames have depth): the grids are initialised by fusing the depth
  frames (:mod:`.depth_init`), then refined photometrically with rays sampled in a band of
  ``cfg.band`` metres around the observed depth, plus an L1 depth loss.
* **RGB-only** (the paper's setting): grids start empty (``alpha_init``) and coarse over the
  camera frusta; whole rays are marched with occupancy skipping and low-alpha skipping. At
  ``cfg.shrink_at`` the grid is cropped to what has become dense (most of the frusta box is
  outside the room, and every node costs the optimiser and the total variation each step), and
  at ``cfg.upsample_at`` it is upsampled (progressive scaling, cropped again). Upsampling keeps
  the density per metre, so the finer grid renders as the coarse one did.

Both add total-variation regularisation. A checkpoint is written every ``cfg.checkpoint_every``
steps and at the end; a fit given an existing checkpoint resumes from it. An interrupt
(``KeyboardInterrupt`` or the cancel token) leaves the last complete checkpoint in place.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field as dc_field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..jobs import CancelToken, Progress, check, report
from .checkpoint import load_checkpoint, save_checkpoint
from .config import FieldConfig
from .frames import FrameData, Split, depth_bounds, frustum_bounds, split_frames
from .grid import GridGeometry

log = logging.getLogger(__name__)


@dataclass
class FieldResult:
    """A fitted field and what is known about it.

    metrics : ``psnr_heldout``, ``depth_err_median_m``, ``psnr_novel``, ``depth_err_novel_m``,
        ``psnr_train_last`` (None where not computable), with frame counts.
    seconds : wall time of fitting (initialisation and optimisation, not evaluation).
    cpu_seconds : CPU time of this process over the same span (all threads; on a shared machine
        it tells the algorithm's cost apart from waiting for a core).
    """

    field: object
    config: FieldConfig
    mode: str
    steps: int
    seconds: float
    split: Split
    metrics: dict = dc_field(default_factory=dict)
    eval_seconds: float = 0.0
    cpu_seconds: float = 0.0
    checkpoint: Path | None = None
    resumed_from: int | None = None

    @property
    def grid_shape(self) -> tuple[int, int, int]:
        return self.field.geometry.shape


class _RayPool:
    """All training pixels as tensors; draws random ray batches (origins, dirs, rgb, depth)."""

    def __init__(self, data: FrameData, need_depth: bool, device: str) -> None:
        import torch

        self.h, self.w = data.hw
        self.images = torch.from_numpy(data.images.reshape(-1, 3))
        self.depth = None if data.depth is None else torch.from_numpy(
            data.depth.reshape(-1).astype(np.float32))
        self.K = torch.as_tensor(data.K, dtype=torch.float32)
        self.R = torch.as_tensor(data.c2w[:, :3, :3], dtype=torch.float32)
        self.t = torch.as_tensor(data.c2w[:, :3, 3], dtype=torch.float32)
        self.device = device
        if need_depth:
            self.pool = (self.depth > 0).nonzero().squeeze(1)
            if len(self.pool) == 0:
                raise InputError("the depth frames have no valid pixel")
        else:
            self.pool = None
        self.n = len(self.images) if self.pool is None else len(self.pool)

    def sample(self, n: int, gen):
        import torch

        pick = torch.randint(self.n, (n,), generator=gen)
        flat = pick if self.pool is None else self.pool[pick]
        f = flat // (self.h * self.w)
        pix = flat % (self.h * self.w)
        v = (pix // self.w).float()
        u = (pix % self.w).float()
        K = self.K[f]
        d_cam = torch.stack([(u - K[:, 0, 2]) / K[:, 0, 0], (v - K[:, 1, 2]) / K[:, 1, 1],
                             torch.ones_like(u)], 1)
        dirs = torch.einsum("nij,nj->ni", self.R[f], d_cam)
        rgb = self.images[flat].float() / 255.0
        depth = None if self.depth is None else self.depth[flat]
        dev = self.device
        return (self.t[f].to(dev), dirs.to(dev), rgb.to(dev),
                None if depth is None else depth.to(dev))


def _optimiser(field, cfg: FieldConfig):
    import torch

    groups = [{"params": [field.density], "lr": cfg.lr_density, "base_lr": cfg.lr_density},
              {"params": [field.colour], "lr": cfg.lr_colour, "base_lr": cfg.lr_colour}]
    if field.mlp is not None:
        groups.append({"params": list(field.mlp.parameters()), "lr": cfg.lr_mlp,
                       "base_lr": cfg.lr_mlp})
    fused = field.density.device.type in ("cpu", "cuda")
    return torch.optim.Adam(groups, betas=(0.9, 0.99), fused=fused)


def visible_bounds(fld, cfg: FieldConfig, origins, dirs, chunk: int = 4096):
    """(2, 3) world box of the samples of rays ``origins``, ``dirs`` (R, 3) whose rendering
    weight exceeds ``cfg.shrink_threshold`` (None if none does).

    Density that no training ray sees (behind walls, grown while the walls were still
    transparent) is above any alpha threshold but carries no weight, so this box is the part of
    the scene the frames show.
    """
    import torch

    from .density_volume import DensityVolume
    from .render import march_samples

    volume = DensityVolume(fld)
    step = cfg.step_ratio * fld.geometry.voxel_size
    lo, hi = None, None
    with torch.no_grad():
        for a in range(0, len(origins), chunk):
            o, d = origins[a:a + chunk], dirs[a:a + chunk]
            t, steps, valid = march_samples(o, d, fld.geometry.bounds, step, cfg.near, cfg.far,
                                            False)
            w = volume.weights(o, d, t, steps) * valid
            ray, k = (w > cfg.shrink_threshold).nonzero(as_tuple=True)
            if len(ray) == 0:
                continue
            pts = o[ray] + d[ray] * t[ray, k][:, None]
            p_lo, p_hi = pts.amin(0), pts.amax(0)
            lo = p_lo if lo is None else torch.minimum(lo, p_lo)
            hi = p_hi if hi is None else torch.maximum(hi, p_hi)
    if lo is None:
        return None
    return np.stack([lo.cpu().numpy(), hi.cpu().numpy()]).astype(np.float64)


def _crop(fld, cfg: FieldConfig, voxel_size: float, rays=None) -> bool:
    """Move ``fld`` onto a grid of spacing ``voxel_size`` over the box of the nodes whose
    one-voxel alpha exceeds ``cfg.shrink_threshold`` — or, given training ``rays`` (origins,
    dirs), of what they see (:func:`visible_bounds`) — plus a margin; False when empty."""
    box = (fld.occupied_bounds(cfg.shrink_threshold) if rays is None
           else visible_bounds(fld, cfg, *rays))
    if box is None:
        return False
    old = fld.geometry
    margin = cfg.bounds_margin + old.voxel_size
    lo = np.maximum(box[0] - margin, old.bounds[0])
    hi = np.minimum(box[1] + margin, old.bounds[1])
    # snap the new origin to an old node, so that old nodes stay nodes: resampling is then
    # exact at them (a shifted lattice would blur the grid by interpolating it)
    origin = np.asarray(old.origin)
    lo = origin + np.floor((lo - origin) / old.voxel_size + 1e-6) * old.voxel_size
    fld.regrid(GridGeometry.from_bounds(np.stack([lo, hi]), voxel_size))
    return True


def _progressive_scaling(fld, cfg: FieldConfig, shrink: bool, rays=None) -> None:
    """Halve the voxel size; with ``shrink`` (RGB-only, whose first box comes from the camera
    frusta) the new grid also shrinks to the box of what the coarse grid found occupied (as
    DVGO's fine stage does), or of what the training ``rays`` see (see :func:`_crop`)."""
    if not (shrink and _crop(fld, cfg, fld.geometry.voxel_size / 2.0, rays)):
        fld.upsample()


def _crop_rays(pool, cfg: FieldConfig, step: int):
    """Training rays to find the visible box with (a generator of their own: the training
    ray stream stays what it was)."""
    import torch

    gen = torch.Generator().manual_seed(cfg.seed + 7919 * (step + 1))
    o, d, _, _ = pool.sample(min(65536, pool.n), gen)
    return o, d


def initial_geometry(train: FrameData, cfg: FieldConfig, depth_guided: bool) -> GridGeometry:
    """The coarsest grid of the fit: bounds from depth (or camera frusta), coarse spacing."""
    bounds = (depth_bounds(train, cfg.bounds_margin) if depth_guided
              else frustum_bounds(train, cfg.far, cfg.bounds_margin))
    return GridGeometry.from_bounds(bounds, cfg.voxel_size * 2 ** cfg.coarse_levels)


def fit(data: FrameData, cfg: FieldConfig, split: Split | None = None,
        progress: Progress | None = None, cancel: CancelToken | None = None,
        checkpoint: str | Path | None = None, resume: bool = True, rgb_only: bool = False,
        device: str = "cpu", evaluate: bool = True) -> FieldResult:
    """Fit a field to the training frames of ``data`` and evaluate it on the held-out ones.

    Parameters
    ----------
    data : the frames (with depth for the depth-guided path).
    cfg : the configuration (see :mod:`.config` for the presets).
    split : train / held-out frames; default every 8th frame held out.
    checkpoint : file to write checkpoints to, and to resume from when it exists and ``resume``.
    rgb_only : ignore depth even if the frames have it (the paper's setting).
    device : "cpu" or "cuda".
    evaluate : render the held-out frames at the end and fill ``metrics``.
    """
    import torch

    from .depth_init import init_from_depth
    from .model import make_field
    from .render import render_band, render_march

    if device.startswith("cuda") and not torch.cuda.is_available():
        raise InputError("--device cuda was asked for but no CUDA GPU is available")
    split = split or split_frames(data, 8)
    if not split.train:
        raise InputError("no training frames")
    depth_guided = data.has_depth and not rgb_only
    mode = "depth-guided" if depth_guided else "rgb-only"
    train = data.subset(split.train)
    t0 = time.perf_counter()
    c0 = time.process_time()
    start, resumed = 0, None
    ckpt = Path(checkpoint) if checkpoint is not None else None
    if ckpt is not None and ckpt.exists() and resume:
        fld, info = load_checkpoint(ckpt, device)
        if info.mode != mode:
            raise InputError(f"the checkpoint was fitted {info.mode}, not {mode}; fit with the "
                             f"same mode or start again (clr3d fit --restart)", ckpt)
        loose = {"iterations": 0, "checkpoint_every": 1}
        if info.config.replace(**loose) != cfg.replace(**loose):
            raise InputError("the checkpoint was fitted with other settings; fit from scratch "
                             "(clr3d fit --restart) or use the same preset", ckpt)
        start = resumed = info.step
        t0 -= info.seconds
        log.info("resuming %s fit from step %d (%s)", mode, start, ckpt)
    else:
        geom = initial_geometry(train, cfg, depth_guided)
        fld = make_field(geom, cfg, device)
        if depth_guided:  # (RGB-only starts with every node occupied, at alpha_init)
            init_from_depth(fld, train, cfg.init_truncation, cfg.init_max_frames,
                            cancel=cancel)
            fld.update_occupancy(cfg.occupancy_threshold)
    log.info("%s fit, grid %s at %.3f m", mode, fld.geometry.shape, fld.geometry.voxel_size)
    pool = _RayPool(train, depth_guided, device)
    gen = torch.Generator().manual_seed(cfg.seed + start)
    opt = _optimiser(fld, cfg)
    step = start
    last_psnr = float("nan")
    for step in range(start, cfg.iterations):
        check(cancel)
        if step in cfg.upsample_at and fld.geometry.voxel_size > cfg.voxel_size * 1.01:
            _progressive_scaling(fld, cfg, shrink=not depth_guided,
                                 rays=None if depth_guided else _crop_rays(pool, cfg, step))
            opt = _optimiser(fld, cfg)
            log.info("step %d: upsampled to %s at %.3f m", step, fld.geometry.shape,
                     fld.geometry.voxel_size)
        elif step in cfg.shrink_at and not depth_guided:
            if _crop(fld, cfg, fld.geometry.voxel_size, _crop_rays(pool, cfg, step)):
                opt = _optimiser(fld, cfg)
                log.info("step %d: cropped to %s", step, fld.geometry.shape)
        if step > start and step % cfg.occupancy_every == 0:
            fld.update_occupancy(cfg.occupancy_threshold)
        decay = cfg.lr_decay ** (step / max(cfg.iterations, 1))
        for g in opt.param_groups:
            g["lr"] = g["base_lr"] * decay
        o, d, rgb, depth = pool.sample(cfg.rays_per_step, gen)
        if depth_guided:
            out = render_band(fld, o, d, depth, cfg.band, cfg.band_samples, True,
                              cfg.background, cfg.fast_alpha_threshold, gen)
        else:
            out = render_march(fld, o, d, cfg.step_ratio * fld.geometry.voxel_size, cfg.near,
                               cfg.far, True, cfg.background, cfg.fast_alpha_threshold, gen)
        mse = torch.mean((out.rgb - rgb) ** 2)
        loss = mse
        if depth_guided and cfg.depth_weight > 0:
            loss = loss + cfg.depth_weight * torch.mean(torch.abs(out.depth - depth))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.tv_weight > 0 and step % cfg.tv_every == 0:  # (not part of the printed loss)
            fld.add_total_variation_grad(cfg.tv_weight * cfg.tv_every)
        opt.step()
        last_psnr = -10.0 * math.log10(max(float(mse.detach()), 1e-10))
        report(progress, step + 1, cfg.iterations,
               f"loss {float(loss.detach()):.4f} psnr {last_psnr:.2f}")
        if ckpt is not None and (step + 1) % cfg.checkpoint_every == 0:
            save_checkpoint(ckpt, fld, cfg, step + 1, mode, time.perf_counter() - t0)
    steps = max(cfg.iterations, start)
    seconds = time.perf_counter() - t0
    if ckpt is not None and (steps != resumed):
        save_checkpoint(ckpt, fld, cfg, steps, mode, seconds)
    result = FieldResult(fld, cfg, mode, steps, seconds, split, checkpoint=ckpt,
                         resumed_from=resumed, cpu_seconds=time.process_time() - c0)
    result.metrics["psnr_train_last"] = None if math.isnan(last_psnr) else round(last_psnr, 3)
    if evaluate:
        result.metrics.update(evaluate_split(fld, data, split, cfg))
        result.eval_seconds = result.metrics.pop("_seconds")
    return result


def evaluate_split(fld, data: FrameData, split: Split, cfg: FieldConfig) -> dict:
    """Held-out and novel-capture-point metrics of a field (keys as in :class:`FieldResult`)."""
    from .evaluate import evaluate_field
    from .views import SurfaceGuide

    t0 = time.perf_counter()
    guide = SurfaceGuide(fld)
    held = evaluate_field(fld, data, split.heldout, cfg, guide)
    novel = evaluate_field(fld, data, split.novel, cfg, guide)
    out = {**held.to_dict("heldout"), **novel.to_dict("novel")}
    out["_seconds"] = time.perf_counter() - t0
    return out
