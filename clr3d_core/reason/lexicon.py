"""English word forms shared by the question generator and the grammar parser.

Plurals (:func:`pluralize` / :func:`singularize` are inverses on every concept word the
generator uses), articles, and the phrases that name relations, comparatives and superlatives.
Concept words are open vocabulary: any word or words not listed here can be a concept.
"""

from __future__ import annotations

_IRREGULAR = {"shelf": "shelves", "bookshelf": "bookshelves", "knife": "knives",
              "person": "people", "leaf": "leaves", "mouse": "mice", "child": "children",
              "foot": "feet", "tooth": "teeth", "man": "men", "woman": "women"}
_IRREGULAR_SINGULAR = {v: k for k, v in _IRREGULAR.items()}
_UNCHANGED = {"glass", "mattress", "grass", "dress", "canvas", "cactus", "lens", "bus",
              "chess", "series", "species", "scissors", "pants", "trousers",
              "shorts", "furniture", "clothes", "news", "sheep", "fish"}


def pluralize(word: str) -> str:
    """The plural of a concept (the last word of a multi-word concept is inflected)."""
    head, _, last = word.rpartition(" ")
    low = last.lower()
    if low in _IRREGULAR:
        plural = _IRREGULAR[low]
    elif low == "tv":
        plural = "tvs"
    elif low.endswith(("s", "x", "z", "ch", "sh")):
        plural = last + "es"
    elif low.endswith("y") and len(low) > 1 and low[-2] not in "aeiou":
        plural = last[:-1] + "ies"
    else:
        plural = last + "s"
    return f"{head} {plural}" if head else plural


def singularize(word: str) -> str:
    """The singular of a (possibly) plural concept; singular words are returned unchanged.
    In "X of Y" only X is a head noun: "chests of drawers" -> "chest of drawers"."""
    if " of " in word:
        left, _, right = word.partition(" of ")
        return f"{singularize(left)} of {right}"
    head, _, last = word.rpartition(" ")
    low = last.lower()
    if low in _IRREGULAR_SINGULAR:
        single = _IRREGULAR_SINGULAR[low]
    elif low in _UNCHANGED or (low.endswith(("ss", "us", "is")) and not low.endswith("eaus")) \
            or len(low) <= 2:
        single = last
    elif low.endswith("ies") and len(low) > 4:
        single = last[:-3] + "y"
    elif low.endswith(("ches", "shes", "xes", "zes", "sses", "uses")):
        single = last[:-2]
    elif low.endswith("s"):
        single = last[:-1]
    else:
        single = last
    return f"{head} {single}" if head else single


def article(word: str) -> str:
    """``word`` with its indefinite article: "a chair", "an armchair"."""
    return f"{'an' if word[:1].lower() in 'aeiou' else 'a'} {word}"


RELATION_PHRASES: dict[str, tuple[str, ...]] = {
    "on_top_of": ("on top of", "on the top of", "on", "atop", "sitting on", "resting on",
                  "placed on", "lying on", "standing on", "set on", "put on", "located on",
                  "sitting on top of", "resting on top of", "placed on top of"),
    "inside": ("inside", "inside of", "in", "within", "contained in", "stored in", "kept in",
               "placed in", "located in", "sitting in", "standing in"),
    "above": ("above", "over", "higher than", "located above", "hanging above", "placed above"),
    "below": ("below", "under", "underneath", "beneath", "lower than", "located below",
              "placed under", "located under"),
    "close": ("close to", "near", "near to", "next to", "nearby", "beside", "by", "close by",
              "in the vicinity of", "adjacent to", "near by", "located near", "placed near",
              "standing near", "placed next to", "located next to", "standing next to",
              "right next to", "not far from", "around", "surrounding", "surround", "placed around",
              "arranged around", "gathered around", "all around"),
    "far": ("far from", "far away from", "a long way from", "distant from", "away from",
            "located far from", "placed far from", "far off from", "far away of"),
}
"""Phrases that name each anchored relation (between and left/right have their own forms)."""

VIEW_PHRASES: dict[str, tuple[str, ...]] = {
    "left": ("on the left", "to the left", "on the left side", "on the left hand side",
             "on your left", "to your left", "on the left of the view", "at the left",
             "on its left", "on my left", "to my left", "on the left hand side of the view",
             "left"),
    "right": ("on the right", "to the right", "on the right side", "on the right hand side",
              "on your right", "to your right", "on the right of the view", "at the right",
              "on its right", "on my right", "to my right", "right"),
}
"""Phrases for left/right under a viewpoint ("Viewing X from Y, ...")."""

COMPARATIVE_PHRASES: dict[str, tuple[str, ...]] = {
    "close": ("closer to", "nearer to", "nearer", "closer"),
    "far": ("farther from", "further from", "farther away from", "further away from",
            "more distant from", "farther", "further"),
    "large": ("larger", "bigger", "greater in size"),
    "small": ("smaller", "tinier", "littler"),
    "left": ("more to the left", "further to the left", "further left", "more left",
             "farther left", "farther to the left"),
    "right": ("more to the right", "further to the right", "further right", "more right",
              "farther right", "farther to the right"),
}

SUPERLATIVE_PHRASES: dict[str, tuple[str, ...]] = {
    "close": ("closest to", "nearest to", "nearest", "closest"),
    "far": ("farthest from", "furthest from", "farthest away from", "furthest away from",
            "most distant from", "most distant", "farthest away", "furthest away", "farthest",
            "furthest"),
    "large": ("largest", "biggest"),
    "small": ("smallest", "tiniest"),
    "left": ("leftmost", "left most", "furthest to the left", "farthest to the left",
             "most to the left", "furthest left", "farthest left"),
    "right": ("rightmost", "right most", "furthest to the right", "farthest to the right",
              "most to the right", "furthest right", "farthest right"),
}

SIZE_WORDS = {"large": "large", "big": "large", "huge": "large", "small": "small",
              "little": "small", "tiny": "small"}
"""Adjectives for the unary relations large and small."""

GENERIC_NOUNS = ("object", "objects", "thing", "things", "item", "items", "anything",
                 "something", "everything", "one", "ones", "stuff")
"""Nouns that mean "any instance" (no concept filter)."""

ROOM_WORDS = ("kitchen", "bedroom", "bathroom", "office", "hallway", "study", "garage",
              "corridor", "hall", "nursery", "pantry", "lounge")
"""One-word room types; any "<word> room" (living room, dining room) is a room type too."""
