"""Grounding typed concepts in the voxel feature grid (paper §4.2): per-voxel scores of a concept
against a vocabulary through text embeddings, and FILTER(concept).

:mod:`.concepts` holds :class:`Grounder` and the default vocabulary; :mod:`.scene_features`
builds (or reuses) a scene's fused voxel feature grid and renders relevancy heatmaps.
"""

from .concepts import (STRUCTURE_LABELS, ConceptScores, Grounder, GroundingConfig,
                       default_vocabulary)

__all__ = ["STRUCTURE_LABELS", "ConceptScores", "Grounder", "GroundingConfig",
           "default_vocabulary"]
