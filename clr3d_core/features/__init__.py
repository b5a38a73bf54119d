"""2D pixel features and their fusion into a voxel feature grid.

:mod:`.fusion` holds the sparse :class:`FeatureGrid` and the closed-form (rendering-weighted mean)
fusion of per-pixel feature maps into it, with an optional L1 refinement.
"""

from .fusion import FeatureGrid, fuse_features, load_feature_grid, refine_l1, save_feature_grid

__all__ = ["FeatureGrid", "fuse_features", "load_feature_grid", "refine_l1", "save_feature_grid"]
