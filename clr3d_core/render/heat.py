"""Per-vertex relevancy of a typed concept: what the ``heatmap`` render mode shows.

A mesh vertex takes the voxel feature of its nearest feature-grid node
(:meth:`clr3d_core.features.fusion.FeatureGrid.query`); a vertex on a surface often lies half a
voxel from the occupied nodes, so where its own nearest node holds no feature the nodes half a
voxel away along +-x, +-y, +-z are tried in turn. The concept's probability at that feature
(:meth:`clr3d_core.grounding.concepts.Grounder.probability`) is the vertex's heat; a vertex with
no feature nearby has heat 0. :func:`concept_heat` does this for a prepared scene (or, for one
without a field, marks the vertices of the label the word names).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import InputError
from ..jobs import CancelToken, Progress

_NUDGES = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1],
                    [0, 0, -1]], np.float64) * 0.5


def vertex_features(grid, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Voxel features at mesh vertices.

    grid : a :class:`~clr3d_core.features.fusion.FeatureGrid`.
    vertices : (V, 3) float world frame, metres.
    Returns (V, D) float32 features (0 where none was found) and (V,) bool ``found``.
    """
    pts = np.asarray(vertices, np.float64).reshape(-1, 3)
    feats = np.zeros((len(pts), grid.dim), np.float32)
    found = np.zeros(len(pts), bool)
    step = float(grid.geometry.voxel_size)
    for nudge in _NUDGES:
        todo = np.flatnonzero(~found)
        if len(todo) == 0:
            break
        f, ok = grid.query(pts[todo] + nudge * step)
        feats[todo[ok]] = f[ok]
        found[todo[ok]] = True
    return feats, found


def vertex_heat(grid, vertices: np.ndarray,
                probability_of: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """(V,) float32 heat in [0, 1] of each vertex: ``probability_of`` ((n, D) features -> (n,)
    probabilities) at its voxel feature, 0 where it has none."""
    feats, found = vertex_features(grid, vertices)
    heat = np.zeros(len(found), np.float32)
    if found.any():
        heat[found] = np.asarray(probability_of(feats[found]), np.float32).reshape(-1)
    return np.clip(heat, 0.0, 1.0)


def concept_heat(scene, prepared, concept: str, stride: int = 2, iterations: int | None = None,
                 view=None, progress: Progress | None = None,
                 cancel: CancelToken | None = None) -> np.ndarray:
    """(V,) float32 relevancy in [0, 1] of ``concept`` at each vertex of ``prepared.mesh``.

    scene : the :func:`clr3d_core.scene.load_scene` result ``prepared`` was made from.
    prepared : a :class:`~clr3d_core.prepare.structures.PreparedScene`.

    With a field checkpoint, the scene's feature grid for ``prepared.features`` is built (or
    reused) by :func:`clr3d_core.grounding.scene_features.scene_features` (pixel-feature stride
    ``stride``; ``iterations`` of the fast preset if a field must be fitted) and the concept is
    grounded at the vertices as the module docstring says: the grounding of ``clr3d ground``. A
    prepared scene without a field (built straight from labelled voxels) has no features to
    ground in; its heat is then 1 on the vertices labelled with the vocabulary label the word
    names (synonyms through text embeddings, as questions match them; ``view`` is a
    :class:`~clr3d_core.prepare.PreparedView` to reuse) and 0 elsewhere.
    """
    from ..field.checkpoint import checkpoint_path
    from ..reason.sceneview import normalize_concept

    word = normalize_concept(concept)
    if not word:
        raise InputError("the concept to show is empty; type a word such as 'chair'")
    mesh = prepared.mesh
    if not checkpoint_path(prepared.root).is_file():
        from ..prepare.view import PreparedView

        label = (view if view is not None else PreparedView(prepared)).named_label(word)
        names = [normalize_concept(n) for n in mesh.concept_names]
        return np.isin(mesh.concept, [k for k, n in enumerate(names) if n == label]
                       ).astype(np.float32)
    from ..features.extractors import get_extractor
    from ..grounding import Grounder
    from ..grounding.scene_features import scene_features
    from ..jobs import check

    ext = get_extractor(prepared.features, stride=stride)
    sf = scene_features(scene, ext, prepared.features, stride, iterations=iterations,
                        progress=progress, cancel=cancel)
    check(cancel)
    grounder = Grounder(sf.grid.features, ext.text_embeddings)
    return vertex_heat(sf.grid, mesh.vertices, lambda f: grounder.probability(word, f))
