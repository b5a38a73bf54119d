"""Other words for the generator's categories, to test concepts never seen in training.

Every pixel (or voxel) classifier here is a set of text embeddings, so a word the encoder was
never trained on is grounded by its text embedding alone; a synonym test swaps a label for
another word for the same thing and checks that the thing is still found.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

SYNONYMS: dict[str, tuple[str, ...]] = {
    "sofa": ("couch",),
    "tv": ("television",),
    "chair": ("armchair",),
    "refrigerator": ("fridge",),
    "bookshelf": ("bookcase",),
    "trash can": ("garbage bin", "wastebasket"),
    "rug": ("carpet",),
    "picture": ("painting",),
    "nightstand": ("bedside table",),
    "wardrobe": ("closet",),
    "stove": ("cooker",),
    "washing machine": ("washer",),
    "pillow": ("cushion",),
    "monitor": ("computer screen",),
    "cup": ("mug",),
    "bathtub": ("tub",),
    "sink": ("washbasin",),
    "cabinet": ("cupboard",),
    "plant": ("houseplant",),
    "microwave": ("microwave oven",),
    "laptop": ("notebook computer",),
    "counter": ("countertop",),
    "dresser": ("chest of drawers",),
    "lamp": ("light",),
}
"""label -> other words for it (at least one each)."""


def synonym_pairs(labels: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """(label, synonym) pairs, for ``labels`` only when given, in a fixed order."""
    keep = set(labels) if labels is not None else None
    return [(lab, syn) for lab, syns in SYNONYMS.items() for syn in syns
            if keep is None or lab in keep]


def synonym_top1(category_features: dict[str, np.ndarray], vocabulary: Sequence[str],
                 embed) -> dict[str, object]:
    """Synonym test on per-category features.

    category_features : label -> (D,) mean feature of that category's pixels or voxels.
    vocabulary : the labels competing (every label of the scene or dataset).
    embed : words -> (n, D) unit text embeddings.

    For each (label, synonym) pair with ``label`` in ``category_features``, the label is replaced
    by the synonym in the vocabulary and the category's feature must score highest against the
    synonym. Returns ``{"top1": fraction right, "pairs": n, "label_top1": fraction of pairs whose
    own label is top-1 (the baseline), "top1_where_label_top1": synonym top-1 among those,
    "results": [{label, synonym, top1, best, label_top1}]}``.
    """
    vocab = list(vocabulary)
    base = np.asarray(embed(vocab), np.float32)
    results = []
    for label, syn in synonym_pairs([k for k in category_features if k in vocab]):
        feat = np.asarray(category_features[label], np.float32)
        own = vocab[int(np.argmax(base @ feat))] == label
        text = base.copy()
        text[vocab.index(label)] = np.asarray(embed([syn]), np.float32)[0]
        best = vocab[int(np.argmax(text @ feat))]
        results.append({"label": label, "synonym": syn, "top1": best == label,
                        "best": syn if best == label else best, "label_top1": own})
    right = sum(r["top1"] for r in results)
    own = [r for r in results if r["label_top1"]]
    return {"top1": right / len(results) if results else 0.0, "pairs": len(results),
            "label_top1": len(own) / len(results) if results else 0.0,
            "top1_where_label_top1": (sum(r["top1"] for r in own) / len(own)) if own else 0.0,
            "results": results}
