"""The paper's GET_INSTANCE: DBSCAN on the voxels of one concept (3D-CLR §4.3, appendix).

Nodes of the concept with density above 0.5 are clustered by DBSCAN with ``eps = 1.5``,
``min_samples = 2`` and the L1 (manhattan) metric on integer voxel indices. With these values two
nodes are neighbours only when they share a face (L1 distance 1), and a node with no face
neighbour is noise: the clusters are the 6-connected components with more than one node.
"""

from __future__ import annotations

import numpy as np


def dbscan_clusters(ijk: np.ndarray, eps: float = 1.5, min_samples: int = 2) -> np.ndarray:
    """DBSCAN cluster id per node, -1 for noise.

    ijk : (n, 3) int64 voxel indices of the nodes of one concept.
    Returns (n,) int64 cluster ids 0..k-1 (in order of first appearance), -1 = noise.
    """
    ijk = np.asarray(ijk)
    if len(ijk) == 0:
        return np.zeros(0, np.int64)
    from sklearn.cluster import DBSCAN

    labels = DBSCAN(eps=eps, min_samples=min_samples, metric="manhattan",
                    algorithm="kd_tree").fit_predict(ijk.astype(np.float64))
    return labels.astype(np.int64)
