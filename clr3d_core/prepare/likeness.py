"""How much each instance of a prepared scene looks like each concept.

An instance's *likeness* to a label is the mean, over the instance's voxels, of the grounding
classifier's probability of that label (:meth:`~clr3d_core.grounding.concepts.Grounder.
label_probabilities`: the softmax of the voxel features against the default vocabulary). Its
own label usually has the highest mean, but not always by much: a dining table grounded as
"coffee table" keeps a fair "table" probability, a cup merged into its table's instance lends the
table some "cup". The executor uses it to resolve "the table" when no instance was labelled table
(presupposition, :mod:`clr3d_core.reason.executor`).
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)


def instance_likeness(probabilities: np.ndarray, node_instance: np.ndarray,
                      n_instances: int) -> np.ndarray:
    """(n_instances, K) float32 mean of ``probabilities`` (M, K) over the voxels of each
    instance (``node_instance`` (M,) int64 ids 0..n_instances-1, -1: none); rows of zeros for
    instances without voxels."""
    probs = np.asarray(probabilities, np.float32)
    inst = np.asarray(node_instance, np.int64)
    if probs.ndim != 2 or len(probs) != len(inst):
        raise ValueError(f"probabilities {probs.shape} and node_instance {inst.shape} disagree")
    keep = (inst >= 0) & (inst < n_instances)
    sums = np.zeros((n_instances, probs.shape[1]), np.float64)
    np.add.at(sums, inst[keep], probs[keep])
    counts = np.bincount(inst[keep], minlength=n_instances)[:n_instances]
    return (sums / np.maximum(counts, 1)[:, None]).astype(np.float32)


def lseg_probabilities(scene, points: np.ndarray, label_names: tuple[str, ...]) -> np.ndarray:
    """(M, K) float32 probabilities of ``label_names`` at the voxel centres ``points`` (M, 3)
    world frame of a scene prepared with ``lseg`` labels, from the grounding features the labels
    came from (:func:`~clr3d_core.segment.sources.lseg_scene_features` with
    :func:`~clr3d_core.segment.sources.field_voxels`'s defaults and the shipped context head;
    cached)."""
    from ..grounding.concepts import Grounder
    from ..grounding.context_head import resolve_head
    from ..segment.sources import lseg_scene_features

    ext, sf = lseg_scene_features(scene, ctx_head=resolve_head("default"))
    feats, found = sf.grid.query(np.asarray(points, np.float64))
    if not found.all():
        log.warning("%d of %d labelled voxels are not in the grounding grid; they count as "
                    "like nothing", int((~found).sum()), len(found))
    probs = Grounder(feats, ext.text_embeddings, label_names).label_probabilities()
    return np.asarray(probs, np.float32)
