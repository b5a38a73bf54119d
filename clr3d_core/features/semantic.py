"""The ``semantic`` extractor: each pixel's feature is the text embedding of its instance's label.

This is the paper's "w/ Semantic" diagnostic: it reads the scene's ground-truth instance masks
(``semantic/``) and labels (``semantic.json``), so it is an upper bound, used only when asked for.
Pixels whose instance id is 0 or has no label get the zero vector (they add nothing to a dot
product with a text embedding); every other pixel is a unit vector.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from ..errors import InputError, SceneError
from .extractors import check_image, check_stride, output_size
from .text import DIM

log = logging.getLogger(__name__)


class SemanticExtractor:
    """Per-pixel label embeddings from instance masks.

    Parameters
    ----------
    stride : output map is sampled at the centres of ``stride`` x ``stride`` pixel cells:
        (ceil(H / stride), ceil(W / stride)).
    text_encoder : something with ``encode(words) -> (n, 384)``; the default MiniLM if None.
    labels : instance id -> label, used when ``extract`` is given no scene (else the scene's).
    """

    name = "semantic"
    dim = DIM
    needs_ground_truth = True

    def __init__(self, stride: int = 2, text_encoder=None,
                 labels: dict[int, str] | None = None) -> None:
        self.stride = check_stride(stride)
        self._text = text_encoder
        self.labels = dict(labels or {})

    @property
    def text_encoder(self):
        if self._text is None:
            from .text import default_text_encoder

            self._text = default_text_encoder()
        return self._text

    def text_embeddings(self, words: Sequence[str]) -> np.ndarray:
        """(n, 384) float32 unit MiniLM embeddings: the space this extractor's pixels live in."""
        return self.text_encoder.encode(list(words))

    def features_from_ids(self, ids: np.ndarray, labels: dict[int, str]) -> np.ndarray:
        """Label embeddings of an instance-id map.

        ids : (H, W) integer instance ids (0 = none).
        labels : instance id -> label.
        Returns (ceil(H / stride), ceil(W / stride), 384) float32: unit vectors, 0 where the id
        has no label.
        """
        ids = np.asarray(ids)
        if ids.ndim != 2 or not np.issubdtype(ids.dtype, np.integer):
            raise InputError(f"instance ids must be a (H, W) integer map, got {ids.dtype} "
                             f"{ids.shape}")
        s = self.stride
        h, w = output_size(*ids.shape, s)
        rows = np.minimum(np.arange(h) * s + s // 2, ids.shape[0] - 1)
        cols = np.minimum(np.arange(w) * s + s // 2, ids.shape[1] - 1)
        sub = ids[rows][:, cols]
        present = [int(i) for i in np.unique(sub) if i > 0 and int(i) in labels]
        words = sorted({labels[i] for i in present})
        table = np.zeros((int(sub.max(initial=0)) + 1, DIM), np.float32)
        if words:
            emb = self.text_embeddings(words)
            where = {wd: k for k, wd in enumerate(words)}
            for i in present:
                table[i] = emb[where[labels[i]]]
        return table[np.clip(sub, 0, None)]

    def extract(self, image: np.ndarray, frame=None, scene=None) -> np.ndarray:
        """(ceil(H / stride), ceil(W / stride), 384) float32 label embeddings of ``frame``.

        image : (H, W, 3) uint8, the frame's colour image (only its size is used).
        frame : the :class:`~clr3d_core.scene.Frame` whose ``semantic_path`` is read (required).
        scene : its :class:`~clr3d_core.scene.SceneData` (labels from ``semantic.json``); without
            it the ``labels`` given at construction are used.
        """
        from ..scene.images import load_semantic

        image = check_image(image)
        if frame is None:
            raise InputError("the 'semantic' extractor needs the frame (its instance mask)")
        if frame.semantic_path is None:
            raise SceneError("the 'semantic' extractor needs semantic images; this frame has "
                             "none (use the 'lseg' extractor instead)", frame.image_path)
        labels = dict(scene.labels) if scene is not None and scene.labels else self.labels
        if not labels and scene is not None and scene.ground_truth is not None:
            labels = scene.ground_truth.labels()
        if not labels:
            raise SceneError("the 'semantic' extractor needs instance labels (semantic.json)",
                             scene.root if scene is not None else frame.semantic_path)
        ids = load_semantic(frame)
        if ids.shape != image.shape[:2]:
            raise SceneError(f"semantic map is {ids.shape}, the image {image.shape[:2]}",
                             frame.semantic_path)
        return self.features_from_ids(ids, labels)
