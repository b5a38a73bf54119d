"""Example questions for one scene, written with the labels of its own instances.

:func:`example_questions` fills a fixed set of question forms (every family, a viewpoint, a
yes/no comparison, room questions where there are several rooms) with the scene's labels, so
that a user sees what can be asked in words the scene answers to. ``clr3d ask SCENE
--examples`` asks them; the workstation lists them under its question box. Every example is
read by the grammar parser (``tests/test_reason_examples.py``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from .lexicon import article, pluralize

SUPPORTS = ("table", "coffee table", "desk", "counter", "nightstand", "dresser", "tv stand",
            "cabinet", "bed", "shelf", "bookshelf", "sofa", "wardrobe")
"""Labels that other objects stand on, preferred for "What is on top of the X?"."""
VIEWERS = ("sofa", "bed", "desk", "table", "counter", "toilet", "dresser", "wardrobe")
"""Labels a person stands or sits at, preferred as the viewpoint of left / right."""


def example_questions(labels: Sequence[str], room_types: Sequence[str] = ()) -> list[str]:
    """Questions about a scene whose instances carry ``labels`` (one per instance, repeats
    allowed) and whose rooms are of ``room_types``: none when it has no instance.

    Labels found once are used for definite descriptions ("the sofa"), the most frequent
    label for counts; a form whose slots the scene cannot fill is left out.
    """
    counts = Counter(w.replace("_", " ") for w in labels if w)
    if not counts:
        return []
    by_count = sorted(counts, key=lambda w: (-counts[w], w))
    unique = sorted(w for w in counts if counts[w] == 1)
    supports = [w for w in SUPPORTS if w in unique]
    out = [f"How many {pluralize(by_count[0])} are there?", "What is the largest object?"]
    if supports:
        out.append(f"How many objects are on top of the {supports[0]}?")
    if unique:
        a = supports[0] if supports else unique[0]
        out += [f"What is the closest object to the {a}?",
                f"How many objects are close to the {a}?"]
        other = next((w for w in by_count if w != a), None)
        if other is not None:
            out.append(f"Is there {article(other)} close to the {a}?")
        if counts[by_count[0]] > 1:  # so not the one-off label a
            out.append(f"Are all the {pluralize(by_count[0])} close to the {a}?")
    if len(unique) >= 2:
        viewer = next((w for w in VIEWERS if w in unique), unique[1])
        target = "tv" if "tv" in unique and viewer != "tv" else next(w for w in unique
                                                                      if w != viewer)
        out += [f"Which is larger, the {unique[0]} or the {unique[1]}?",
                f"Viewing the {target} from the {viewer}, how many objects are on the left?"]
    if len(unique) >= 3:
        out.append(f"Is the {unique[1]} closer to the {unique[0]} than the {unique[2]}?")
    if len(by_count) >= 2:
        out.append(f"Are there more {pluralize(by_count[0])} than {pluralize(by_count[1])}?")
    if len(room_types) > 1:
        out.append(f"How many rooms have {pluralize(by_count[0])}?")
        if unique:
            out.append(f"What type of room is the {unique[0]} in?")
    return out
