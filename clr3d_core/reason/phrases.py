"""Noun phrases of the grammar parser, and how they compile to program steps.

``[det] [large|small] NOUN [modifier]`` where a modifier is a relation phrase and a noun phrase
("on top of the table", "close to the sofa", "inside the bookshelf"), "between NP and NP", "on
the left/right" (under a viewpoint), or a room ("in the kitchen", "in the room with the bed").
Modifiers nest to the right: "the cup on the table close to the sofa" is the cup on (the table
close to the sofa). Concept words are open vocabulary and kept in the singular. A head that is
no name of a thing is refused with a :class:`ParseError` saying what can be asked, rather than
kept as an unknown concept that some label would then answer for: a clause ("what colour is
the table" -> "colour is the table"; "what is the table made of"), an attribute (colour,
shape, material), a colour, material or state word ("the red chair", "is the cup empty?": the
features know kinds only), a degree other than size ("taller"), a superlative inside a
description ("the largest table", asked on its own instead), a number ("are there two
chairs?", "exactly one lamp"), a bare pronoun ("what type of room is this?", "the closest
object to me"), a possessive ("the bed's pillow"), a place in the room ("what is in the
corner?"), left/right without a viewpoint, or a part of the room (wall, floor, ceiling, door,
window: segmentation makes no instance of them, so "is there a picture on the wall?" would take
the picture for the wall). Sentences are in :mod:`clr3d_core.reason.grammar`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import InputError
from .builder import ProgramBuilder
from .lexicon import (GENERIC_NOUNS, RELATION_PHRASES, ROOM_WORDS, SIZE_WORDS,
                      SUPERLATIVE_PHRASES, VIEW_PHRASES, singularize)

EXAMPLES = (
    "How many chairs are there?",
    "Is there a cup on top of the table?",
    "What is on top of the coffee table?",
    "How many rooms have beds?",
    "Which is closer to the sofa, the tv or the bed?",
    "What is the largest object?",
    "Are there more chairs than tables?",
    "Viewing the tv from the sofa, is there a lamp on the left?",
)


class ParseError(InputError):
    """A question the grammar cannot read; the message says why and gives examples."""

    def __init__(self, question: str, why: str) -> None:
        self.question, self.why = question, why
        examples = "\n".join(f"  {e}" for e in EXAMPLES)
        super().__init__(f"cannot understand {question!r}: {why}.\nQuestions that can be "
                         f"asked look like:\n{examples}")


# --- normalisation -----------------------------------------------------------------------------

_CONTRACTIONS = (("what's", "what is"), ("there's", "there is"), ("where's", "where is"),
                 ("which's", "which is"), ("that's", "that is"), ("it's", "it is"),
                 ("don't", "do not"), ("doesn't", "does not"), ("aren't", "are not"),
                 ("isn't", "is not"), ("how's", "how is"), ("whats", "what is"),
                 ("r", "are"), ("u", "you"), ("pls", "please"), ("plz", "please"))
_PREFIXES = ("can you tell me", "could you tell me", "would you tell me", "please tell me",
             "could you please", "can you please", "would you please",
             "tell me", "please", "i want to know", "i would like to know", "do you know",
             "i wonder", "so", "ok", "okay", "hey", "now", "and")
_SUFFIXES = ("please", "in the scene", "in the house", "in this house", "in this room",
             "in the room", "in this scene", "in the whole house", "here", "at all",
             "in total", "altogether", "overall", "that you can see", "you can see", "anywhere",
             "around", "around here", "in view", "in sight", "for me", "present", "visible",
             "can you see", "do you see", "are there", "is there", "in there", "there")


_STATEMENT_PREFIXES = ("would you say that", "would you say", "do you think that",
                       "do you think", "is it true that", "is it the case that")
"""Prefixes before a statement ("would you say the tv is smaller than the cabinet"): the
statement is asked as its question ("is the tv smaller than the cabinet")."""


def _as_question(statement: str) -> str:
    """"the tv is smaller than X" -> "is the tv smaller than X"; "there are chairs" -> "are
    there chairs"; anything else unchanged."""
    m = re.match(r"^(?:(?P<there>there) (?P<v0>is|are)|(?P<np>(?:the|a|an|all the|every) .+?) "
                 r"(?P<v>is|are)) (?P<rest>.+)$", statement)
    if m is None:
        return statement
    if m.group("there"):
        return f"{m.group('v0')} there {m.group('rest')}"
    return f"{m.group('v')} {m.group('np')} {m.group('rest')}"


def normalize(question: str) -> str:
    """Lower case, punctuation off (commas kept as " , "), contractions expanded, a statement
    after "would you say" asked as its question."""
    s = question.lower().replace("\u2019", "'").replace("-", " ")
    s = re.sub(r"\b([a-z])\.([a-z])\.?(?![a-z])", r"\1\2", s)  # "t.v." -> "tv"
    for a, b in _CONTRACTIONS:
        s = re.sub(rf"\b{re.escape(a)}\b", b, s)
    s = re.sub(r"[;:]", ",", s)
    s = re.sub(r"[?!.\"]", " ", s)
    s = s.replace(",", " , ")
    s = " ".join(s.split())
    changed = True
    while changed:
        changed = False
        for p in _PREFIXES:
            if s.startswith(p + " "):
                s, changed = s[len(p) + 1:].lstrip(" ,"), True
    for p in _STATEMENT_PREFIXES:
        if s.startswith(p + " "):
            s = _as_question(s[len(p) + 1:].lstrip(" ,"))
            break
    return s.strip(" ,")


def strip_suffixes(s: str, suffixes=_SUFFIXES) -> str:
    """``s`` without trailing filler ("in the room", "please", "are there")."""
    changed = True
    while changed:
        changed = False
        for suf in suffixes:
            if s.endswith(" " + suf):
                s, changed = s[: -len(suf) - 1].rstrip(" ,"), True
    return s


def alternation(phrases) -> str:
    """A regex alternation of the phrases, longest first."""
    return "|".join(re.escape(p) for p in sorted(set(phrases), key=len, reverse=True))


# --- noun phrases ------------------------------------------------------------------------------

_DETERMINERS = ("the", "a", "an", "any", "some", "all the", "all", "this", "that", "these",
                "those", "at least one", "one", "other", "another")
_FILLERS = ("that is", "which is", "that are", "which are", "who is", "that", "which", "is",
            "are", "being", "located", "positioned", "found", "present", "currently",
            "situated", "kept", "lying", "sitting", "standing", "resting", "placed", "stored",
            "hanging", "hung", "seen", "visible", "there", "sit", "sits", "lie", "lies", "hang",
            "hangs")
_ANCHOR_DET = ("the ", "a ", "an ", "this ", "that ", "any ", "some ")
_REL_BY_PHRASE = sorted(((p, r) for r, ps in RELATION_PHRASES.items() for p in ps),
                        key=lambda x: -len(x[0]))
_VIEW_BY_PHRASE = sorted(((p, r) for r, ps in VIEW_PHRASES.items() for p in ps),
                         key=lambda x: -len(x[0]))
_ROOM_WITH = ("in the room with", "in the room that has", "in the room containing",
              "in the room which has", "in the room that contains", "in the room where there is",
              "in the room where there are", "in the same room as", "in the room of",
              "in a room with", "in the room having", "in the room holding")
_OTHER_ROOMS = ("in the other rooms", "in other rooms", "in the remaining rooms",
                "in the rest of the house", "in all other rooms", "in any other room",
                "in the other room", "elsewhere", "in the rest of the rooms")
_WHOLE_SCENE = ("in the room", "in this room", "in the scene", "in the house", "in this house")
WHOLE_SCENE_NOUNS = ("the room", "this room", "the scene", "this scene", "the house", "this house",
                     "the apartment", "the place", "the space", "it")
"""Phrases that mean the whole scene ("does the house have a kitchen")."""


@dataclass
class NP:
    """A parsed noun phrase: head concept (None = any object), size, modifiers."""

    concept: str | None = None
    size: str | None = None
    room: tuple[str, "str | NP"] | None = None  # ("type", word) | ("has"/"lacks", NP)
    relation: tuple[str, tuple["NP", ...]] | None = None  # (relation, anchor NPs)
    view: str | None = None  # "left" / "right"

    def is_plain_kind(self) -> bool:
        """A kind of object and nothing more ("a bed", not "a large bed in the kitchen")."""
        return self.concept is not None and (self.size, self.room, self.relation,
                                             self.view) == (None, None, None, None)


# Verbs dropped from the end of a head ("chairs sitting near ..."); never words that are also
# nouns of concepts ("tv stand", "rest", "set").
_HEAD_FILLERS = frozenset(("that", "which", "is", "are", "located", "placed", "sitting",
                           "standing", "lying", "resting", "found", "kept", "situated", "sit",
                           "sits", "lie", "lies", "hang", "hangs", "hanging", "stored",
                           "present", "visible"))

# Words that make a head no name of a thing (see the module docstring): a clause ("what colour
# is the table" -> head "colour is the table"; "what is the table made of" -> "table made of"),
# a quantity, a degree, a pronoun, a trailing preposition, an attribute the operators do not
# query.
_CLAUSE_WORDS = frozenset(("is", "are", "was", "were", "be", "the", "a", "an", "does", "do",
                           "did", "has", "have", "had"))
_QUANTITY_WORDS = frozenset(("two", "three", "four", "five", "six", "seven", "eight", "nine",
                             "ten", "more", "most", "fewer", "fewest", "less", "least",
                             "many", "much", "as", "than", "several", "multiple", "exactly",
                             "number", "difference"))
_NEEDS_VIEWPOINT = "left and right need a viewpoint: start with 'Viewing the tv from the sofa, ...'"
NEGATIONS = ("negations are not understood; ask 'Is there a chair?' or 'How many rooms have no "
             "chairs?'")
"""Why a negation is refused, wherever in the question it is found."""
_UNSUPPORTED_DEGREES = frozenset(("taller", "tallest", "shorter", "shortest", "higher",
                                  "highest", "lower", "lowest", "wider", "widest", "longer",
                                  "longest", "heavier", "heaviest", "older", "oldest", "newer",
                                  "newest"))
_SUPERLATIVE_WORDS = frozenset(w for ps in SUPERLATIVE_PHRASES.values() for p in ps
                               for w in p.split() if w.endswith(("est", "most")) and w != "most")
_PRONOUNS = frozenset(("this", "that", "these", "those", "it", "they", "them", "here",
                      "there"))
_PERSONS = frozenset(("me", "you", "us", "i", "we", "myself"))
"""Pronouns of people, never part of an object's name ("what are you seeing on the table")."""
_PLACE_WORDS = frozenset(("corner", "corners", "middle", "centre", "center", "edge", "side"))
"""Heads that name a place in the room, not an object ("what is in the corner?")."""
_PART_WORDS = frozenset(("leg", "drawer", "handle", "knob", "armrest", "backrest", "lid",
                         "wheel", "tabletop", "table top", "headboard", "hinge"))
"""Heads that name a part of an object ("how many legs does the table have?"): instances are
whole objects, so a part is never found, and its text would be grounded as its object."""
_PREPOSITIONS = frozenset(("of", "to", "from", "with", "by", "on", "in", "at", "for", "near",
                          "made", "under", "below", "above", "over", "beside", "behind",
                          "inside", "next", "between"))
_ATTRIBUTE_WORDS = frozenset(("colour", "color", "colours", "colors", "material", "materials",
                              "shape", "texture", "pattern"))
_ASK_INSTEAD = "ask what objects are, how many there are, where they are or how they compare"
# Colours, materials and states of objects: the pixel features are aligned with the text of
# object kinds only, so "the red chair" would be grounded as "chair" and "is the cup empty?" as
# "is there a cup?". ("light" is a lamp, "glass" and "wood" are also things, so they are not here.)
_DESCRIPTIVE_WORDS = {
    "colour": frozenset(("red", "green", "blue", "yellow", "white", "black", "brown", "grey",
                         "gray", "orange", "pink", "purple", "beige", "golden", "silver")),
    "material": frozenset(("wooden", "metal", "metallic", "plastic", "leather", "fabric",
                           "marble", "ceramic", "wicker")),
    "state": frozenset(("empty", "full", "open", "closed", "broken", "clean", "dirty", "tidy",
                        "messy", "comfortable", "bright", "lit", "dusty", "new", "old")),
}


_NOT_ROOM_TYPES = frozenset(("the", "other", "every", "each", "all", "any", "some", "no", "one",
                             "another", "which", "what", "this", "that", "same", "whole"))
"""First words of "<word> room" that make no room type ("every room", "the same room")."""


def room_type_of(words: str) -> str | None:
    """The room type a phrase names ("the kitchen", "living room"), or None."""
    w = words
    for d in ("the ", "a ", "an "):
        if w.startswith(d):
            w = w[len(d):]
    if w in ROOM_WORDS or singularize(w) in ROOM_WORDS:
        return singularize(w)
    parts = w.split()
    if len(parts) == 2 and parts[1] in ("room", "rooms") and parts[0] not in _NOT_ROOM_TYPES:
        return f"{parts[0]} room"
    return None


def _stand_verb(head: list[str]) -> bool:
    """The head ends in the verb "stand" after a plural noun ("chairs stand near the bed"), not
    in a concept's noun ("tv stand")."""
    return len(head) >= 2 and head[-1] == "stand" and singularize(head[-2]) != head[-2]


def _strip_fillers(s: str) -> str:
    changed = True
    while changed:
        changed = False
        for f in sorted(_FILLERS, key=len, reverse=True):
            if s.startswith(f + " "):
                s, changed = s[len(f) + 1:], True
    return s


def _modifier_at(rest: str, q: str) -> tuple[str, object] | None:
    """A modifier starting at ``rest`` (text after the head), or None."""
    rest = _strip_fillers(rest)
    for p in _OTHER_ROOMS:
        if rest == p:
            return ("other_rooms", None)
    for p in sorted(_ROOM_WITH, key=len, reverse=True):
        if rest.startswith(p + " "):
            return ("room_has", parse_np(rest[len(p) + 1:], q))
    if rest.startswith("in "):
        rt = room_type_of(rest[3:])
        if rt is not None:
            return ("room_type", rt)
        if rest in _WHOLE_SCENE:
            return ("scene", None)
    for p in ("in between", "between"):
        if rest.startswith(p + " "):
            m = re.match(r"^(.+?) and (.+)$", rest[len(p) + 1:])
            if not m:
                raise ParseError(q, "'between' needs two objects: 'between the X and the Y'")
            return ("relation", ("between", (parse_np(m.group(1), q), parse_np(m.group(2), q))))
    for p, side in _VIEW_BY_PHRASE:
        if rest == p:
            return ("view", side)
    for p, rel in _REL_BY_PHRASE:
        if rest.startswith(p + " ") and rest[len(p) + 1:].startswith(_ANCHOR_DET):
            anchor = parse_np(rest[len(p) + 1:], q)
            room = room_type_of(anchor.concept) if anchor.concept and rel == "inside" else None
            if room is not None:  # "the lamp in the bedroom on the nightstand"
                return ("room_type_and", (room, anchor))
            return ("relation", (rel, (anchor,)))
    return None


def parse_np(text: str, q: str) -> NP:
    """Parse a noun phrase (see the module docstring); ``q`` is the question, for errors."""
    s = text.strip(" ,")
    for d in sorted(_DETERMINERS, key=len, reverse=True):
        if s.startswith(d + " "):
            s = s[len(d) + 1:]
            break
    m = re.match(rf"^(.*?) (?:that|which) (?:is|are) ({alternation(SIZE_WORDS)})$", s)
    np = NP()
    if m:
        s, np.size = m.group(1), SIZE_WORDS[m.group(2)]
    words = s.split()
    if not words:
        raise ParseError(q, "an object is missing")
    head_end = len(words)
    mod = None
    for i in range(len(words)):
        mod = _modifier_at(" ".join(words[i:]), q)
        if mod is not None:
            head_end = i
            break
    head = words[:head_end]
    while head and head[0] in SIZE_WORDS:
        np.size = SIZE_WORDS[head.pop(0)]
    while head and (head[-1] in _HEAD_FILLERS or _stand_verb(head)):
        head.pop()
    if any(w in ("no", "not", "none", "without", "nor") for w in head):
        raise ParseError(q, NEGATIONS)
    if any(w in ("or", "and", ",", "nor") for w in head):
        raise ParseError(q, "ask about one kind of object at a time")
    said = head[0] if len(head) == 1 and head[0] in _PRONOUNS else next(
        (w for w in head if w in _PERSONS), None)
    if said is not None:
        raise ParseError(q, f"{said!r} does not say which object: name it, as in 'What "
                            f"type of room is the bed in?'")
    if len(head) == 1 and head[0] in _PLACE_WORDS:
        raise ParseError(q, f"the {head[0]} of the room is a place, not an object: ask what is "
                            f"close to an object ('What is next to the bed?')")
    if singularize(" ".join(head)) in _PART_WORDS:
        raise ParseError(q, f"parts of objects ({' '.join(head)!r}) are not told apart: CLR3D "
                            f"finds whole objects; ask about those ('How many tables are "
                            f"there?')")
    if any("'" in w for w in head):
        raise ParseError(q, "possessives are not understood: name the object and where it is "
                            "('Is there a pillow on the bed?')")
    if head and head[0] in _ATTRIBUTE_WORDS:
        raise ParseError(q, f"an object's {head[0]} is not something asked about here: "
                            f"{_ASK_INSTEAD}")
    for kind, words in _DESCRIPTIVE_WORDS.items():
        said = next((w for w in head if w in words), None)
        if said is not None:
            raise ParseError(q, f"objects are told apart by kind, not by {kind} ({said!r}): "
                                f"{_ASK_INSTEAD}")
    if any(w in _UNSUPPORTED_DEGREES for w in head):
        raise ParseError(q, "sizes are compared as larger / smaller and largest / smallest "
                            "('Is the plant larger than the chair?')")
    if any(w in _SUPERLATIVE_WORDS for w in head):
        raise ParseError(q, "a superlative is asked on its own, as in 'Which table is the "
                            "largest?' or 'What is the closest object to the sofa?'")
    if any(w in _QUANTITY_WORDS or w.isdigit() for w in head):
        raise ParseError(q, "numbers of objects are asked as 'How many chairs are there?' or "
                            "'Are there more chairs than tables?'")
    if any(w in ("left", "right") for w in head):
        raise ParseError(q, _NEEDS_VIEWPOINT)
    if any(w in _CLAUSE_WORDS for w in head) or (head and head[-1] in _PREPOSITIONS):
        raise ParseError(q, f"{' '.join(head)!r} is not the name of an object")
    if any(w in _PREPOSITIONS and w != "of" for w in head[1:-1]):
        raise ParseError(q, f"{' '.join(head)!r} is not the name of an object: say which one "
                            f"it is related to, as in 'How many cups are on the table?'")
    noun = " ".join(head)
    if noun and noun not in GENERIC_NOUNS:
        from ..grounding.concepts import STRUCTURE_LABELS

        if noun in ("room", "rooms"):
            raise ParseError(q, "rooms can be counted ('How many rooms have beds?') but not "
                                "used as objects here")
        if singularize(noun) in STRUCTURE_LABELS:
            raise ParseError(q, f"the {singularize(noun)} is part of the room, not an object "
                                f"questions can be about: ask about the objects ('Is there a "
                                f"picture?', 'What is on top of the dresser?')")
        np.concept = singularize(noun)
    if mod is not None:
        kind, value = mod
        if kind == "room_has":
            np.room = ("has", value)
        elif kind == "room_type":
            np.room = ("type", value)
        elif kind == "room_type_and":  # the room's own modifiers are the object's
            room, rest = value
            if rest.room is not None or rest.size is not None:
                raise ParseError(q, f"'{' '.join(words[head_end:])}' says two places at once")
            np.room, np.relation, np.view = ("type", room), rest.relation, rest.view
        elif kind == "other_rooms":
            np.room = ("other", None)
        elif kind == "relation":
            np.relation = value
        elif kind == "view":
            np.view = value
    if np.concept is None and np.size is None and np.room is None and np.relation is None \
            and np.view is None:
        if noun in GENERIC_NOUNS:
            raise ParseError(q, "say which objects: name a kind ('How many chairs are "
                                "there?') or where they are ('How many objects are on top of "
                                "the table?')")
        raise ParseError(q, f"say which objects ({text.strip()!r} names none)")
    return np


# --- compiling noun phrases ----------------------------------------------------------------------

@dataclass
class ParseContext:
    """The program being built, the question (for errors) and the viewpoint, if any."""

    b: ProgramBuilder
    q: str
    view: tuple[NP, NP] | None = None  # (target, viewer)


def _rooms_node(c: ParseContext, room) -> int:
    kind, value = room
    if kind == "type":
        return c.b.rooms(value, "type")
    if not isinstance(value, NP) or value.concept is None:
        raise ParseError(c.q, "say what the room has: 'the room with the bed'")
    return c.b.rooms(value.concept, kind)


def objects(c: ParseContext, np: NP) -> int:
    """The node (a set of objects) a noun phrase denotes."""
    pool = None
    if np.room is not None:
        if np.room[0] == "other":
            raise ParseError(c.q, "'the other rooms' only works after 'in the room with ...'")
        pool = c.b.room_objects(_rooms_node(c, np.room))
    node = c.b.filter(np.concept, within=pool) if np.concept is not None else pool
    if np.size is not None:
        node = c.b.relate(np.size, (), within=node)
    if np.relation is not None:
        rel, anchors = np.relation
        node = c.b.relate(rel, tuple(obj(c, a) for a in anchors), within=node)
    if np.view is not None:
        node = c.b.relate(np.view, _view_anchors(c), within=node)
    if node is None:
        raise ParseError(c.q, "say which objects")
    return node


def obj(c: ParseContext, np: NP) -> int:
    """The node of the one object a (definite) noun phrase refers to."""
    return c.b.unique(objects(c, np))


def _view_anchors(c: ParseContext) -> tuple[int, int]:
    if c.view is None:
        raise ParseError(c.q, _NEEDS_VIEWPOINT)
    view, c.view = c.view, None  # the viewpoint's own objects cannot use left/right
    try:
        return obj(c, view[0]), obj(c, view[1])
    finally:
        c.view = view


def anchors_for(c: ParseContext, rel: str, anchor_text: str) -> tuple[int, ...]:
    if rel in ("left", "right"):
        return _view_anchors(c)
    if rel in ("close", "far"):
        t = re.sub(r"^(?:to|from|away from|of) ", "", anchor_text.strip(" ,"))
        if not t:
            raise ParseError(c.q, f"'{rel}' needs an object to compare with")
        return (obj(c, parse_np(t, c.q)),)
    return ()
