"""Words for things that no label of the grounding vocabulary is: open-set rejection of typed words.

A typed concept outside the vocabulary names the label whose MiniLM text embedding is the most
similar to it (:func:`~clr3d_core.grounding.concepts.nearest_label`), when the cosine reaches
``NAME_SIMILARITY`` (0.35). MiniLM, however, puts two unrelated nouns at a cosine of 0.3-0.5:
"dog" is 0.435 from "plant", "car" 0.476 from "plant", "piano" 0.459 from "desk", "elephant"
0.403 from "chair", while the true synonym "painting" is 0.405 from "picture". No threshold
tells them apart, and "how many dogs are there?" counted the plants.

So a word is also compared with :data:`FOREIGN_WORDS`, common nouns for things outside any
indoor vocabulary (animals, people, vehicles, food, weather and landscape, clothing, tools,
sport and music, ...): it names a label only when that label is more similar to it than every
foreign word. "purple elephant" is nearest to "elephant" and names nothing; "couch" (0.856 to
"sofa") still names the sofa. The list holds no household object, nothing a label of the
default vocabulary stands for, and no synonym of :data:`~clr3d_core.features.synonyms.SYNONYMS`
or of the unseen-concepts split (``tests/test_grounding_foreign.py`` checks that each of those
names what it named without the list, and that words absent from the list for things outside
the vocabulary name nothing).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

FOREIGN_WORDS: tuple[str, ...] = (
    # animals
    "animal", "dog", "cat", "horse", "cow", "pig", "sheep", "goat", "chicken", "duck", "bird",
    "eagle", "owl", "fish", "shark", "whale", "dolphin", "lizard", "frog", "insect",
    "spider", "butterfly", "mouse", "rabbit", "lion", "tiger", "bear", "wolf", "fox",
    "elephant", "monkey", "deer", "camel", "zebra", "kangaroo", "penguin", "dinosaur",
    # people
    "person", "man", "woman", "child", "baby", "doctor", "teacher", "soldier", "police officer",
    "king", "friend", "family",
    # vehicles and transport
    "car", "truck", "bus", "train", "bicycle", "motorcycle", "boat", "ship", "airplane",
    "helicopter", "rocket", "tractor", "taxi",
    # food and drink
    "food", "apple", "banana", "orange", "grape", "strawberry", "lemon", "potato", "carrot",
    "tomato", "bread", "cheese", "egg", "meat", "pizza", "cake", "cookie", "chocolate", "soup",
    "rice", "milk", "juice", "wine", "beer", "water",
    # weather, landscape and outdoors
    "weather", "rain", "snow", "wind", "storm", "sun", "moon", "star", "sky", "cloud",
    "mountain", "hill", "river", "lake", "sea", "ocean", "beach", "island", "desert",
    "volcano", "road", "street", "bridge", "city", "village", "park", "farm", "field", "fire",
    "stone", "sand", "ice",
    # clothing and body
    "shirt", "dress", "trousers", "jacket", "shoe", "boot", "hat", "glove", "sock",
    "hand", "foot", "head", "face", "eye", "heart",
    # tools, weapons and machines outdoors
    "hammer", "screwdriver", "saw", "shovel", "knife", "sword", "gun", "axe", "robot",
    "engine", "battery",
    # sport, games, music
    "ball", "football", "basketball", "tennis", "golf", "game", "toy", "guitar", "piano",
    "violin", "drum", "trumpet", "music", "song",
    # abstract things and materials
    "money", "idea", "number", "sound", "love", "war", "history", "science",
    "language", "metal", "gold", "plastic",
)
"""Common nouns for things that are none of the vocabulary's labels (see the module docstring)."""


FOREIGN_ROOMS: tuple[str, ...] = (
    "garage", "attic", "basement", "cellar", "hallway", "corridor", "staircase", "laundry room",
    "utility room", "garden", "balcony", "porch", "terrace", "gym", "library", "playroom",
    "storage room", "workshop", "sunroom", "lobby", "classroom", "shop", "church", "theatre",
    "hospital room", "prison cell",
)
"""Rooms and places the generator never makes, for room types: "how many garages are there?"
names no room type (by similarity alone "garage" named "bedroom", "corridor" "bathroom")."""


def foreign_embeddings(embed: Callable[[Sequence[str]], np.ndarray],
                       words: tuple[str, ...] = FOREIGN_WORDS) -> np.ndarray:
    """(len(words), D) float32 unit text embeddings of ``words`` (:data:`FOREIGN_WORDS` or
    :data:`FOREIGN_ROOMS`) by ``embed`` (words -> (n, D) unit embeddings; MiniLM's are cached,
    so only the first call of a process encodes them)."""
    return np.asarray(embed(list(words)), np.float32)
