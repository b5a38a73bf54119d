"""Rule 1b of the default instance method: a row of objects of one label cut at a colour seam.

Counters in a kitchen run stand end to end along one wall, flush, one worktop height: their
labelled voxels are one fragment whose footprint, a long narrow strip, fits one long counter,
and the size prior (:mod:`.instances`, rule 1) has no reason to split it; if it did, the two
halves would share their whole cross-section and join again. What tells them apart is colour:
each counter has its own cabinet paint and worktop stone, and the colour changes at the joint.

A fragment is a *row* when its footprint's long side (along its principal xy axis) is at least
``cfg.seam_run`` times its short side. Its nodes are binned into slices one lattice cell thick
across that axis and into lattice levels in z; a cut between two slices is scored by

* ``between``: the distance between the mean colours of the two sides, level by level (a
  counter's plinth, doors and worktop differ from each other, so only like is compared with
  like), averaged over the levels both sides hold, each weighted by the smaller side's node
  count there;
* ``within``: how far each (slice, level) mean colour lies from its side's mean at that level,
  averaged over each side's nodes, the two sides' figures averaged (at least 1e-3);

and ``score = between / within``. A cut is *allowed* when its score is a peak of that profile
(no lower than at the cuts one slice either side: a cut beside the seam of a short end panel
scores high too, but less than the seam itself) and both sides are whole objects of the row:
each at least as long along the axis as the row is wide (the parts of a row of counters are
still counters lying along it, while a cut across a bed between its duvet and its sheet leaves
two pieces wider than long). The fragment is cut at the allowed cut of highest score when that
score is at least ``cfg.seam_score`` and both sides have a footprint (holes up to a median
footprint filled) of at least ``cfg.seam_part`` times the category's smallest usual single
footprint (:meth:`~.prior.SizePrior.least`; fused labels leave gaps in a worktop under the
things on it, so a whole counter may measure less than the smallest counter did on exact
voxels). Each side is then tried again (a run of three counters). Small categories (median
footprint under ``cfg.small_cells`` lattice cells: pictures, books, plants) are never cut:
their slices are mostly boundary; nor are thin ones, whose median footprint divided by their
median long side (the prior's :attr:`~.prior.SizePrior.side`; unknown: not cut) is under
``cfg.seam_depth``: a tv's or a mirror's face shows an image, not one paint, and its colours
step where the picture does.

On the semantic labels of the 40 training and validation scenes of the decision sets
(``dec_single``, ``dec_multi``, ``t_sr``; segmented with the rule off, shipped prior), the
three fragments that each held two counters scored 1.67, 3.64 and 4.76 at their best allowed
cut; of the 355 other instances of the categories the rule may cut, none scored above 1.46
(a tv stand, whose tv's label bleeds onto it; next a cabinet at 1.40), so ``seam_score``
1.5 leaves a thin margin on both sides and is the one setting to revisit with more data.
Off without node colours (the mesh source) and with ``cfg.seam_score`` 0.
"""

from __future__ import annotations

import numpy as np

from .config import SegmentConfig
from .prior import SizePrior, footprint_area
from .structures import VoxelLabels


def seam_scores(s_bin: np.ndarray, z_bin: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """(n_slices + 1,) score of a cut before each slice (see the module docstring; 0 where a
    side is empty or the two sides share no level).

    s_bin, z_bin : (n,) int64 slice and level index of each node, from 0; colours : (n, 3).
    """
    ns, nz = int(s_bin.max()) + 1, int(z_bin.max()) + 1
    cnt = np.zeros((ns, nz))
    acc = np.zeros((ns, nz, 3))
    np.add.at(cnt, (s_bin, z_bin), 1.0)
    np.add.at(acc, (s_bin, z_bin), colours)
    scores = np.zeros(ns + 1)
    for c in range(1, ns):
        sides = [(cnt[:c], acc[:c]), (cnt[c:], acc[c:])]
        n_side = [k.sum(0) for k, _ in sides]
        mean = [a.sum(0) / np.maximum(n, 1.0)[:, None] for (_, a), n in zip(sides, n_side)]
        both = (n_side[0] > 0) & (n_side[1] > 0)
        if not both.any():
            continue
        w = np.minimum(n_side[0], n_side[1])[both]
        between = float((np.linalg.norm(mean[0][both] - mean[1][both], axis=1) * w).sum()
                        / w.sum())
        within = []
        for (k, a), mu in zip(sides, mean):
            held = k > 0
            cell_mean = a[held] / k[held][:, None]
            level_mean = np.broadcast_to(mu, a.shape)[held]
            within.append(float((np.linalg.norm(cell_mean - level_mean, axis=1) * k[held]).sum()
                                / k[held].sum()))
        scores[c] = between / max(float(np.mean(within)), 1e-3)
    return scores


def split_seams(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
                cfg: SegmentConfig) -> list[np.ndarray]:
    """Rule 1b (module docstring) on one fragment of label ``name``: its nodes ``members``
    (indices into ``voxels``) cut at colour seams into the objects of a row, or ``[members]``.
    """
    cell = voxels.voxel_size
    if voxels.colours is None or cfg.seam_score <= 0 or not prior.knows(name) \
            or prior.median[name] < cfg.small_cells * cell * cell \
            or prior.median[name] < cfg.seam_depth * prior.side.get(name, np.inf) \
            or len(members) < 2 * cfg.min_voxels:  # no two parts would pass the noise rule
        return [members]
    pts = voxels.points[members]
    xy = pts[:, :2] - pts[:, :2].mean(0)
    axis = np.linalg.svd(xy, full_matrices=False)[2]
    along, across = xy @ axis[0], xy @ axis[1]
    width = float(np.ptp(across)) + cell
    if float(np.ptp(along)) + cell < cfg.seam_run * width:
        return [members]
    s_bin = np.rint((along - along.min()) / cell).astype(np.int64)
    z_bin = np.rint((pts[:, 2] - pts[:, 2].min()) / cell).astype(np.int64)
    scores = seam_scores(s_bin, z_bin, np.asarray(voxels.colours, np.float64)[members])
    least = cfg.seam_part * prior.least(name)
    hole = prior.median[name]
    n_slices = int(s_bin.max()) + 1
    cuts = np.arange(n_slices + 1)
    peak = np.r_[False, (scores[1:-1] >= scores[:-2]) & (scores[1:-1] >= scores[2:]), False]
    allowed = peak & (np.minimum(cuts, n_slices - cuts) * cell >= width)
    c = int(np.argmax(np.where(allowed, scores, 0.0)))
    left = s_bin < c
    if not allowed[c] or scores[c] < cfg.seam_score \
            or min(footprint_area(pts[left], cell, hole),
                    footprint_area(pts[~left], cell, hole)) < least:
        return [members]
    return [p for side in (members[left], members[~left])
            for p in split_seams(voxels, side, name, prior, cfg)]
