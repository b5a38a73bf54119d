"""Grounding typed concepts in the voxel feature grid (paper §4.2): per-voxel scores of a concept
against a vocabulary through text embeddings, and FILTER(concept).

:mod:`.concepts` holds :class:`Grounder` and the default vocabulary; :mod:`.superpoints`
over-segments a field's voxels (colour, density normals) and pools features or label votes
over the segments; :mod:`.scene_features` builds (or reuses) a scene's fused voxel feature grid,
pools it over superpoints and renders relevancy heatmaps.
"""

from .concepts import (STRUCTURE_LABELS, ConceptScores, Grounder, GroundingConfig,
                       default_vocabulary)
from .superpoints import SuperpointConfig, Superpoints

__all__ = ["STRUCTURE_LABELS", "ConceptScores", "Grounder", "GroundingConfig",
           "SuperpointConfig", "Superpoints", "default_vocabulary"]
