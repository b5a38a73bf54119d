"""The executor's view of a prepared scene, with open-vocabulary concept matching.

An instance of a prepared scene carries the vocabulary label its voxels were grounded to. The
vocabulary of matching is the scene's label names and the default one
(:func:`~clr3d_core.grounding.concepts.default_vocabulary`). A concept word of a question
matches the instance when it *names* that label: the word is the label itself, or — for a word
outside the vocabulary, such as a synonym never seen in training
("couch", "fridge") — the label whose text embedding (MiniLM) is the most similar to the word's,
provided the similarity is at least ``min_similarity``. A word inside the vocabulary names only
itself, so "chair" never matches an armchair. A word for something outside the vocabulary
names nothing even so when a word of :data:`~clr3d_core.grounding.foreign.FOREIGN_WORDS` is at
least as similar to it as the label (``open_set``): "how many dogs are there?" is 0, not the
number of plants ("dog" is 0.435 from "plant"). Room types are matched against the room types
of the generator the same way, the foreign words being rooms it never makes
(:data:`~clr3d_core.grounding.foreign.FOREIGN_ROOMS`): "how many garages are there?" is 0, not
the number of bedrooms.

:meth:`PreparedView.likeness` is how much an instance looks like the label a word names (its
mean probability of that label, :mod:`clr3d_core.prepare.likeness`): what the executor resolves
"the <concept>" with when no instance carries the label (presupposition).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np

from ..reason.sceneview import Instance, Room, normalize_concept
from .structures import PreparedScene



class PreparedView:
    """A :class:`~clr3d_core.reason.sceneview.SceneView` over a :class:`PreparedScene`.

    embed : words -> (n, D) unit text embeddings; the MiniLM encoder when None.
    min_similarity : the cosine a word must reach to name a label (``NAME_SIMILARITY``).
    open_set : whether a word nearer a foreign word than every label names nothing.
    """

    def __init__(self, prepared: PreparedScene,
                 embed: Callable[[Sequence[str]], np.ndarray] | None = None,
                 min_similarity: float | None = None, open_set: bool = True) -> None:
        from ..datagen.catalog import ROOM_TYPES
        from ..grounding.concepts import NAME_SIMILARITY, default_vocabulary

        if embed is None:
            from ..features.text import encode_texts as embed
        self.prepared = prepared
        self.min_similarity = NAME_SIMILARITY if min_similarity is None else float(min_similarity)
        self._embed = embed
        self._open_set = open_set
        self._foreign: dict[tuple[str, ...], np.ndarray] = {}  # foreign words' embeddings
        self._labels = tuple(dict.fromkeys(normalize_concept(w) for w in (
            *prepared.label_names, *default_vocabulary())))
        self._room_types = tuple(dict.fromkeys((*ROOM_TYPES, *(r.type for r in prepared.rooms))))
        self.named_label = lru_cache(maxsize=4096)(self._named_label)
        like = prepared.instance_likeness
        self._likeness = None if like is None else {
            inst.id: row for inst, row in zip(prepared.instances, np.asarray(like, np.float32))}
        self._column = {normalize_concept(n): k for k, n in enumerate(prepared.label_names)}
        self.named_room_type = lru_cache(maxsize=256)(self._named_room_type)

    def instances(self) -> Sequence[Instance]:
        return self.prepared.instances

    def rooms(self) -> Sequence[Room]:
        return self.prepared.rooms or (Room(0, "room"),)

    def _nearest(self, word: str, choices: tuple[str, ...],
                 foreign: np.ndarray | None = None) -> str | None:
        from ..grounding.concepts import nearest_label

        if word in choices or not choices:
            return word if word in choices else None
        vecs = np.asarray(self._embed([word, *choices]), np.float32)
        best = nearest_label(vecs[0], vecs[1:], self.min_similarity, foreign)
        return choices[best] if best >= 0 else None

    def _foreign_of(self, words: tuple[str, ...]) -> np.ndarray | None:
        """Embeddings of ``words`` (a foreign list) on first use; None without ``open_set``."""
        from ..grounding.foreign import foreign_embeddings

        if not self._open_set:
            return None
        if words not in self._foreign:
            self._foreign[words] = foreign_embeddings(self._embed, words)
        return self._foreign[words]

    def _named_label(self, concept: str) -> str | None:
        """The vocabulary label a concept word names, or None."""
        from ..grounding.foreign import FOREIGN_WORDS

        word = normalize_concept(concept)
        return self._nearest(word, self._labels,
                             None if word in self._labels else self._foreign_of(FOREIGN_WORDS))

    def _named_room_type(self, room_type: str) -> str | None:
        """The room type a word names, or None (also when it is nearer a place the generator
        never makes, :data:`~clr3d_core.grounding.foreign.FOREIGN_ROOMS`)."""
        from ..grounding.foreign import FOREIGN_ROOMS

        word = normalize_concept(room_type)
        return self._nearest(word, self._room_types,
                             None if word in self._room_types else self._foreign_of(FOREIGN_ROOMS))

    def matches(self, instance: Instance, concept: str) -> bool:
        label = self.named_label(concept)
        return label is not None and normalize_concept(instance.label) == label

    def likeness(self, instance: Instance, concept: str) -> float:
        """Mean probability, over the instance's voxels, of the label ``concept`` names (0 when
        it names none, or the scene's labels carry no probabilities)."""
        label = self.named_label(concept)
        if self._likeness is None or label not in self._column or instance.id not in self._likeness:
            return 0.0
        return float(self._likeness[instance.id][self._column[label]])

    def room_matches(self, room: Room, room_type: str) -> bool:
        word = normalize_concept(room_type)
        return room.type == word or room.type == self.named_room_type(word)
