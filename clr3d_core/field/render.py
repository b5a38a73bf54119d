"""Volume rendering of a :class:`~clr3d_core.field.model.RadianceField`.

Samples are laid out densely per ray, ``[R, S]``, for compositing, but only the samples that
matter are looked up (packed): a sample outside the grid or in unoccupied space (its nearest
node unoccupied) is skipped before its corners are even computed, and a sample whose rendering
weight is below ``fast_alpha_threshold`` is skipped before the colour lookup (DVGO's low-alpha
skipping).

Two samplers feed the same compositor:

* :func:`band_samples` — ``S`` samples in a band of half-width ``band`` metres around a known
  surface depth per ray (the observed depth when fitting with depth, the ray-cast iso-surface
  when rendering a new camera). Space in front of the band is taken as empty.
* :func:`march_samples` — whole-ray marching at a fixed metric step between the ray's entry to
  and exit from the grid box (RGB-only fitting, and rays that miss the iso-surface).

Ray ``t`` is depth along camera z (directions have camera-z component 1, see
:mod:`.frames`), so the depth output is directly comparable to depth maps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import corners


@dataclass
class RenderOutput:
    """Per-ray results: rgb (R, 3), depth (R,) along camera z, acc (R,) accumulated opacity.

    ``depth`` is the expected depth with the remaining transmittance placed at the last sample.
    """

    rgb: object
    depth: object
    acc: object


def _uniform(shape, like, gen):
    """Uniform [0, 1) noise of ``shape`` on ``like``'s device, drawn from the CPU generator
    ``gen`` (so a seeded fit is reproducible on any device; None: torch's global one)."""
    import torch

    return torch.rand(shape, generator=gen).to(like.device, like.dtype)


def band_samples(depth_center, dir_norm, band: float, n: int, jitter: bool, gen=None):
    """Sample depths ``t`` (R, S) and metric step lengths (R, S) in a band around ``depth_center``.

    depth_center : (R,) surface depth along camera z; dir_norm : (R,) length of the ray direction.
    jitter : move each sample by up to half a step, with noise from the ``torch.Generator`` gen.
    """
    import torch

    half_t = band / dir_norm
    lin = torch.linspace(-1.0, 1.0, n, device=depth_center.device)
    t = depth_center[:, None] + lin[None, :] * half_t[:, None]
    step_t = (2.0 * half_t / (n - 1))[:, None].expand(-1, n)
    if jitter:
        t = t + (_uniform(t.shape, t, gen) - 0.5) * step_t
    t = t.clamp_min(1e-3)
    return t, step_t * dir_norm[:, None]


def ray_box(origins, dirs, bounds: np.ndarray, near: float, far: float):
    """Entry and exit ``t`` (R,) of rays with the box ``bounds`` (2, 3), clipped to [near, far]."""
    import torch

    lo = torch.tensor(bounds[0], dtype=origins.dtype, device=origins.device)
    hi = torch.tensor(bounds[1], dtype=origins.dtype, device=origins.device)
    safe = torch.where(dirs.abs() < 1e-9, torch.full_like(dirs, 1e-9), dirs)
    t0, t1 = (lo - origins) / safe, (hi - origins) / safe
    t_in = torch.minimum(t0, t1).amax(1).clamp_min(near)
    t_out = torch.maximum(t0, t1).amin(1).clamp_max(far)
    return t_in, t_out


def march_samples(origins, dirs, bounds: np.ndarray, step_m: float, near: float, far: float,
                  jitter: bool, max_samples: int = 1024, gen=None):
    """Whole-ray samples: ``t`` (R, S), metric steps (R, S) and validity (R, S) bool."""
    import torch

    dir_norm = dirs.norm(dim=1)
    t_in, t_out = ray_box(origins, dirs, bounds, near, far)
    step_t = step_m / dir_norm
    span = ((t_out - t_in) / step_t).clamp_min(0)
    n = int(min(max(float(span.max()) if len(span) else 1.0, 1.0) + 1, max_samples))
    k = torch.arange(n, device=origins.device, dtype=origins.dtype)
    offset = _uniform((len(origins), 1), origins, gen) if jitter else 0.5
    t = t_in[:, None] + (k[None, :] + offset) * step_t[:, None]
    valid = t < t_out[:, None]
    steps = torch.full_like(t, step_m)
    return t, steps, valid


def _transmittance(alpha):
    """(R, S + 1) transmittance in front of each sample (and behind the last) of alphas (R, S)."""
    import torch

    ones = torch.ones(alpha.shape[0], 1, device=alpha.device, dtype=alpha.dtype)
    return torch.cumprod(torch.cat([ones, 1.0 - alpha + 1e-10], 1), 1)


def composite(field, origins, dirs, t, step_m, valid=None, background: float = 0.0,
              fast_alpha_threshold: float = 1e-4) -> RenderOutput:
    """Alpha-composite samples ``t`` (R, S) of rays (origins, dirs (R, 3)) through ``field``.

    step_m : (R, S) metric length each sample stands for; valid : (R, S) bool or None.
    """
    import torch

    r, s = t.shape
    geom = field.geometry
    pts = (origins[:, None, :] + dirs[:, None, :] * t[..., None]).reshape(-1, 3)
    keep = field.occupied_at(pts)
    if valid is not None:
        keep &= valid.reshape(-1)
    idx = keep.nonzero().squeeze(1)
    ck = corners(geom, pts[idx])
    a = field.alpha(ck, step_m.reshape(-1)[idx] / geom.voxel_size)
    alpha = torch.zeros(r * s, device=t.device, dtype=a.dtype).index_put((idx,), a).view(r, s)
    trans = _transmittance(alpha)
    weights = alpha * trans[:, :-1]
    acc = weights.sum(1)
    w_flat = weights.reshape(-1)[idx]
    sel = w_flat.detach() > fast_alpha_threshold
    idx2 = idx[sel]
    rays_of = idx2 // s
    viewdirs = None
    if field.mlp is not None:
        viewdirs = torch.nn.functional.normalize(dirs[rays_of], dim=1)
    rgb_pts = field.rgb(ck.subset(sel), viewdirs)
    rgb = torch.zeros(r, 3, device=t.device, dtype=rgb_pts.dtype).index_add(
        0, rays_of, rgb_pts * w_flat[sel][:, None])
    rgb = rgb + (1.0 - acc)[:, None] * background
    t_last = t[:, -1] if valid is None else torch.where(valid, t, t[:, :1]).amax(1)
    depth = (weights * t).sum(1) + (1.0 - acc) * t_last
    return RenderOutput(rgb, depth, acc)


def render_band(field, origins, dirs, depth_center, band: float, n_samples: int,
                jitter: bool = False, background: float = 0.0,
                fast_alpha_threshold: float = 1e-4, gen=None) -> RenderOutput:
    """Render rays whose surface is near ``depth_center`` (R,) (see :func:`band_samples`)."""
    t, steps = band_samples(depth_center, dirs.norm(dim=1), band, n_samples, jitter, gen)
    return composite(field, origins, dirs, t, steps, None, background, fast_alpha_threshold)


def render_march(field, origins, dirs, step_m: float, near: float, far: float,
                 jitter: bool = False, background: float = 0.0,
                 fast_alpha_threshold: float = 1e-4, gen=None) -> RenderOutput:
    """Render rays by whole-ray marching through the grid box (see :func:`march_samples`)."""
    t, steps, valid = march_samples(origins, dirs, field.geometry.bounds, step_m, near, far,
                                    jitter, gen=gen)
    return composite(field, origins, dirs, t, steps, valid, background, fast_alpha_threshold)
