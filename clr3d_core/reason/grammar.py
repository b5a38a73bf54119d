"""The grammar (rule) parser: an English question -> a :class:`~clr3d_core.reason.program.Program`.

It reads every question template and many other wordings. After normalisation (lower case,
contractions expanded, polite prefixes such as "can you tell me" and trailing "in the room"
dropped) a question is an optional **viewpoint** ("viewing T from V, ...", "looking at T from V,
...", "if you look at T from V, ...", "if you stand at V and look at T, ...", "from V looking at
T, ...", "looking from V towards T, ...", "..., when viewing T from V", "what is left of T
when seen from V", or a viewer alone whose target is the object the sentence takes the side of:
"seen from V, is the lamp to the right of T?", "standing at V, what is to the left of T?"),
needed by left and right, and one **sentence**. Forms no operator answers are refused first,
each with what to ask instead (negations, measurements, equal sizes, "the second largest", "in
front of", "are there more X or Y", "every room" / "all bedrooms", "where are the chairs"); noun
phrases refuse colours, materials and states ("is the cup empty?") and parts of objects ("legs").
The sentences are tried in this order:

1. which-of-two comparisons: "which is closer to C, A or B", "which of A and B is larger",
   "is A or B farther from C", "between A and B, which is more to the left"; and yes/no ones:
   "is A closer to C than B" (EQUAL(RELATION_MORE[close](A, B, C), A)), "is A farther from C
   than from D";
2. size comparisons: "is A larger / smaller than B";
3. count comparisons: "are there more / fewer X than Y", "... X in the room with Z than in the
   other rooms", "... X in the kitchen than in the bedroom", "is the number of X greater than
   the number of Y", "do X outnumber Y", "are there as many X as Y" (EQUAL), "are there more
   rooms with X than with Y";
4. room questions: "how many rooms are there" (FILTER_ROOM[room,type]: every room), "how many
   rooms have (no) X", "how many rooms have both X and Y", "in how many
   rooms is there X", "is there a room with X", "what type of room is X in", "is there a kitchen";
5. superlatives: "is the largest object a bed" / "is the tv the closest object to the sofa"
   (EQUAL), "what is the closest object to X", "which object is farthest from X", "what is
   the largest object (in the kitchen)", "what is the leftmost object", "which of the chairs is
   the largest", "which is the largest of the chairs";
6. queries: "what is on top of X", "what is the object inside X", "what is X (standing) on"
   (of the objects below X, the closest to it);
7. counts: "how many X (are) REL Y", "how many X does the kitchen have";
8. existence: "is there X REL Y", "are there any X", "is the X REL Y", "is the X large",
   "does the room with Y have X", and the workstation's commands "show me / find / highlight
   X" (whether there are any, highlighted; "find the largest X" is the superlative);
9. every one: "are all the chairs near the table", "is every plant small" (EQUAL of the two
   counts).

Noun phrases are in :mod:`clr3d_core.reason.phrases`. A question outside the grammar raises
:class:`~clr3d_core.reason.phrases.ParseError` with examples of what can be asked.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from .builder import ProgramBuilder
from .lexicon import (COMPARATIVE_PHRASES, GENERIC_NOUNS, ROOM_WORDS, SIZE_WORDS,
                      SUPERLATIVE_PHRASES)
from .operators import ANY_ROOM
from .phrases import (NEGATIONS, NP, WHOLE_SCENE_NOUNS, ParseContext, ParseError, alternation,
                      anchors_for, normalize, obj, objects, parse_np, room_type_of,
                      strip_suffixes)
from .program import Program, ProgramError
from .relations import RELATIONS

_COMP = {p: r for r, ps in COMPARATIVE_PHRASES.items() for p in ps}
_SUP = {p: r for r, ps in SUPERLATIVE_PHRASES.items() for p in ps}
_COMP_RE = alternation(_COMP)
_SUP_RE = alternation(_SUP)
_GEN = r"(?:(?:object|thing|item|one|furniture|piece of furniture)s? )"
# Commands of the workstation: "show me the chairs" is whether there are any, highlighted.
_SHOW = (r"find me|find|show me|show|highlight|locate|point out|point to|point at|mark|select|"
         r"look for|search for")

_VIEW_PATTERNS = [re.compile(p) for p in (
    r"^(?:when |if |while )?(?:you are |you're |i am |you |i |we |one )?(?:viewing|looking at|"
    r"facing|view|seeing|watching|observing|look at|looks at|face|faces|see|watch) (?P<t>.+?) "
    r"from (?P<v>.+?) , (?P<rest>.+)$",
    r"^(?:when |if |while )?(?:viewing|looking at|facing) (?P<t>.+?) from (?P<v>.+?) "
    r"(?P<rest>(?:is|are|how|what|which|do|does|can|there)\b.*)$",
    r"^(?:if|when) (?:you|i|one|a person) (?:stand|stands|are standing|am standing|is standing|"
    r"sit|sits|are sitting|am sitting|are|am|is|were|was) (?:at|by|on|next to|near|beside|in "
    r"front of) (?P<v>.+?) (?:and |, )?(?:look|looks|looking|face|faces|facing|looked) (?:at |"
    r"towards |toward |to )?(?P<t>.+?) , (?P<rest>.+)$",
    r"^(?:standing|sitting|from) (?:at |by |on |next to |near |beside )?(?P<v>.+?) (?:and |, )?"
    r"(?:(?:looking|looking straight) (?:at|towards|toward)|facing(?: towards| toward)?) "
    r"(?P<t>.+?) , (?P<rest>.+)$",
    r"^(?:when |if |while )?(?:you are |i am )?(?:looking|facing|seen|viewed|you look|you face) "
    r"from (?P<v>.+?) (?:towards|toward|at|to) (?P<t>.+?) , (?P<rest>.+)$",
    r"^from (?:the viewpoint of |the perspective of |the position of |the point of view of )?"
    r"(?P<v>.+?) (?:, )?(?:looking|facing|towards|toward|looking towards) (?:at |towards "
    r"|toward )?(?P<t>.+?) , (?P<rest>.+)$",
    r"^(?P<rest>.+?) (?:, )?(?:when|if|while) (?:viewing|looking at|facing|you view|you look "
    r"at|you face|viewed) (?P<t>.+?) from (?P<v>.+)$",
    r"^(?P<rest>.+?) (?:, )?(?:viewing|looking at|seen|viewed|as seen) (?P<t>.+?) from "
    r"(?P<v>.+)$",
)]
# "what is (to the) left of T (when) seen from V": the side is of T, the viewer at V looking at T.
_SIDE_OF_VIEW = re.compile(
    r"^(?P<pre>.+?) (?:on |to )?(?:the )?(?P<side>left|right) (?:hand side )?of (?P<t>.+?) "
    r"(?:, )?(?:when |if |as )?(?:it is |you are )?(?:viewed|seen|looked at|looking|watched) "
    r"from (?P<v>.+)$")
# A viewer without a target ("seen from V, ...", "standing at V, ..."): the target is the object
# whose side the rest names ("... is the lamp to the right of T?").
_VIEWER_ONLY = (re.compile(
    r"^(?:when |if |while )?(?:(?:as )?(?:seen|viewed|looking|viewing|watching|looked) )?from "
    r"(?P<v>.+?) , (?P<rest>.+)$"), re.compile(
    r"^(?:when |if |while )?(?:you are |you're |i am |you |i |one )?(?:standing|sitting|stand|"
    r"sit) (?:at|by|on|next to|near|beside|in) (?P<v>.+?) , (?P<rest>.+)$"))
# "..., (when) looking at T" after a viewer without a target: the target.
_TARGET_AFTER = re.compile(r"^(?P<rest>.+?) (?:, )?(?:when |while |if )?(?:you are |you )?"
                           r"(?:looking at|looking towards|looking toward|facing|look at|face) "
                           r"(?P<t>(?:the|a|an|this|that) .+)$")
# "(to / on) the left (hand side) of T" inside a sentence: T runs to the end or to a comma.
_SIDE_OF = re.compile(r"(?:(?<= )|^)(?:on |to )?(?:the )?(?P<side>left|right)(?: hand side| side)? "
                      r"of (?P<t>(?:the|a|an|this|that) [^,]+?)(?= ,|$)")


def _side_of_target(s: str, view: tuple[NP, NP] | None, viewer: NP | None,
                    question: str) -> tuple[str, tuple[NP, NP] | None]:
    """Read "the left of T" in ``s`` against the viewpoint: with ``view`` (T, V) already given,
    T must be its target and the phrase becomes "on the left"; with only a ``viewer`` V, T
    becomes the target. Returns the sentence and the viewpoint."""
    m = _SIDE_OF.search(s) if view is not None or viewer is not None else None
    if m is None:
        if viewer is not None:
            raise ParseError(question, "say what is looked at from there: 'Viewing the tv from "
                                       "the sofa, what is on the left?'")
        return s, view
    target = parse_np(m.group("t"), question)
    if view is None:
        view = (target, viewer)
    elif target != view[0]:
        raise ParseError(question, "left and right are of the object looked at: 'Viewing the "
                                   "tv from the sofa, what is on the left of the tv?'")
    return f"{s[:m.start()]}on the {m.group('side')}{s[m.end():]}", view


def _answer(c: ParseContext, node: int) -> Program:
    return c.b.build(node)


# 1. which of two -------------------------------------------------------------------------------

def _which_of_two(s: str, c: ParseContext) -> Program | None:
    pats = (
        rf"^(?:which|what) {_GEN}?(?:is|lies|sits|stands|appears|seems|one is) (?:the )?"
        rf"(?P<cmp>{_COMP_RE})(?P<anc>(?: .+?)?) , (?P<a>.+?) or (?P<b>.+)$",
        rf"^(?:which|what) (?:one )?of (?:the two |these |the objects |the following )?"
        rf"(?:, )?(?P<a>.+?) (?:and|or) (?P<b>.+?) (?:, )?(?:is|lies|sits|stands|appears) "
        rf"(?:the )?(?P<cmp>{_COMP_RE})(?P<anc>(?: .+)?)$",
        rf"^is (?P<a>.+?) or (?P<b>.+?) (?P<cmp>{_COMP_RE})(?P<anc>(?: .+)?)$",
        rf"^(?:between|of|among) (?P<a>.+?) and (?P<b>.+?) , (?:which|what) {_GEN}?is (?:the )?"
        rf"(?P<cmp>{_COMP_RE})(?P<anc>(?: .+)?)$",
        rf"^(?P<a>(?:the|a) .+?) or (?P<b>(?:the|a) .+?) , (?:which|what) {_GEN}?is (?:the )?"
        rf"(?P<cmp>{_COMP_RE})(?P<anc>(?: .+)?)$",
    )
    for p in pats:
        m = re.match(p, s)
        if m:
            rel = _COMP[m.group("cmp")]
            a, b = obj(c, parse_np(m.group("a"), c.q)), obj(c, parse_np(m.group("b"), c.q))
            anchors = anchors_for(c, rel, m.group("anc"))
            return _answer(c, c.b.query(c.b.more(rel, a, b, anchors)))
    return None


_DISTANCE_COMP = {p: r for p, r in _COMP.items() if r in ("close", "far", "left", "right")}
_DISTANCE_COMP_RE = alternation(_DISTANCE_COMP)
_THE = r"(?:the|a|an|this|that) "


def _distance_yes_no(s: str, c: ParseContext) -> Program | None:
    """Yes/no distance comparisons: "is A closer to C than B" -> EQUAL(RELATION_MORE[close](A,
    B, C), A); "is A closer to C than to D" -> EQUAL(RELATION_MORE[close](C, D, A), C); "more to
    the left than B" under a viewpoint."""
    m = re.match(rf"^(?:is|are) (?P<a>{_THE}.+?) (?P<cmp>{_DISTANCE_COMP_RE})(?P<anc>(?: .+?)?) "
                 rf"than (?P<to>to |from )?(?P<b>{_THE}.+?)(?: is| are| does)?$", s)
    if not m:
        return None
    rel = _DISTANCE_COMP[m.group("cmp")]
    a = obj(c, parse_np(m.group("a"), c.q))
    if m.group("to"):  # two anchors for one object: which of C and D is closer to A
        anc = re.sub(r"^(?:to|from|away from) ", "", m.group("anc").strip())
        if not anc or rel in ("left", "right"):
            raise ParseError(c.q, "distances are compared as 'Which is closer to the sofa, the "
                                  "tv or the lamp?'")
        first, second = obj(c, parse_np(anc, c.q)), obj(c, parse_np(m.group("b"), c.q))
        return _answer(c, c.b.equal(c.b.more(rel, first, second, (a,)), first))
    b = obj(c, parse_np(m.group("b"), c.q))
    return _answer(c, c.b.equal(c.b.more(rel, a, b, anchors_for(c, rel, m.group("anc"))), a))


# 2. object sizes -------------------------------------------------------------------------------

def _size_compare(s: str, c: ParseContext) -> Program | None:
    m = re.match(r"^(?:is|are) (?P<a>(?:the|a|an|this|that) .+?) (?P<cmp>larger|bigger|greater|"
                 r"smaller|tinier|littler) (?:in size )?(?:than|compared to|compared with|in "
                 r"comparison to|in comparison with) (?P<b>.+)$", s)
    if not m:
        return None
    a, b = obj(c, parse_np(m.group("a"), c.q)), obj(c, parse_np(m.group("b"), c.q))
    larger = m.group("cmp") in ("larger", "bigger", "greater")
    return _answer(c, (c.b.larger if larger else c.b.smaller)(a, b))


# 3. count comparisons --------------------------------------------------------------------------

_MORE = {"more": True, "fewer": False, "less": False, "greater": True, "larger": True,
         "higher": True, "bigger": True, "smaller": False, "lower": False}


def _other_np(first: NP, text: str, c: ParseContext) -> NP:
    """The second side of "more X in R than in R2": the same objects in other rooms."""
    t = re.sub(r"^there (?:are|is) ", "", text)
    t = re.sub(r"^(?:the number of|the amount of|the count of|the total of) ", "", t)
    if t.startswith("in ") or t == "elsewhere":
        second = parse_np(f"{first.concept or 'object'} {t}", c.q)
        second.size = first.size
        if second.room == ("other", None):
            if first.room is None or first.room[0] != "has":
                raise ParseError(c.q, "'the other rooms' needs 'in the room with ...' first")
            second.room = ("lacks", first.room[1])
        return second
    return parse_np(t, c.q)


_ROOMS_WITH = r"(?:with|that have|which have|having|containing|that contain)"


def _count_compare(s: str, c: ParseContext) -> Program | None:
    m = re.match(rf"^are there (?P<cmp>more|fewer|less|as many) rooms {_ROOMS_WITH} (?P<a>.+?) "
                 rf"(?:than|as) (?:(?:rooms|those|ones) )?(?:{_ROOMS_WITH} )?(?P<b>.+)$", s)
    if m:  # "are there more rooms with beds than with sofas"
        x, y = (c.b.count_rooms(_rooms_having(m.group(k), c)) for k in ("a", "b"))
        cmp = m.group("cmp")
        if cmp == "as many":
            return _answer(c, c.b.equal(x, y))
        return _answer(c, (c.b.larger if _MORE[cmp] else c.b.smaller)(x, y))
    pats = (
        r"^(?:are there|do you see|can you see|is there|does the (?:scene|house|room) "
        r"(?:have|contain)|do we have|are|does it have|have we got|can you find) "
        r"(?P<cmp>more|fewer|less) (?P<a>.+?) (?:than|compared to|compared with) (?P<b>.+)$",
        r"^is the (?:number|count|amount|total) of (?P<a>.+?) (?P<cmp>greater|larger|higher|"
        r"bigger|smaller|lower|less) than (?P<b>.+)$",
        r"^do (?P<a>.+?) (?P<cmp>outnumber) (?P<b>.+)$",
        r"^are (?:the )?(?P<a>.+?) (?P<cmp>more|less|fewer) numerous than (?P<b>.+)$",
        r"^are there (?P<cmp>more|fewer|less) of (?P<a>.+?) than (?:of )?(?P<b>.+)$",
    )
    m = re.match(r"^(?:does|do) (?P<r1>.+?) (?:have|contain|hold|include) (?P<cmp>more|fewer|"
                 r"less) (?P<a>.+?) than (?P<r2>.+?)(?: does| has| do| have)?$", s)
    if m and m.group("r1") not in WHOLE_SCENE_NOUNS:
        a = m.group("a")
        first = parse_np(f"{a} in {m.group('r1')}", c.q)
        second = parse_np(f"{a} in {re.sub(r'^in ', '', m.group('r2'))}", c.q)
        x, y = c.b.count(objects(c, first)), c.b.count(objects(c, second))
        return _answer(c, (c.b.larger if _MORE[m.group("cmp")] else c.b.smaller)(x, y))
    for p in pats + _EQUAL_COUNTS:
        m = re.match(p, s)
        if m:
            first = parse_np(m.group("a"), c.q)
            second = _other_np(first, m.group("b"), c)
            if first.room is None and second.room is not None and second.room[0] != "other":
                first.room = second.room  # "more chairs than tables in the kitchen": both there
            x, y = c.b.count(objects(c, first)), c.b.count(objects(c, second))
            if p in _EQUAL_COUNTS:
                return _answer(c, c.b.equal(x, y))
            larger = _MORE.get(m.group("cmp"), True)
            return _answer(c, (c.b.larger if larger else c.b.smaller)(x, y))
    return None


_EQUAL_COUNTS = (
    r"^(?:are there|do you see|can you see|is there|do we have) as many (?P<a>.+?) "
    r"as (?P<b>.+?)(?: are| do| there are)?$",
    r"^is the (?:number|count|amount|total) of (?P<a>.+?) (?:equal to|the same as) "
    r"(?:that of )?(?P<b>.+)$",
    r"^(?:are there|is there|do we have) (?:the same number|an equal number|equally many) "
    r"(?:of )?(?P<a>.+?) and (?P<b>.+)$",
)
"""Count equalities ("are there as many X as Y"): EQUAL(COUNT(X), COUNT(Y))."""


# 4. rooms ---------------------------------------------------------------------------------------

def _concept(text: str, c: ParseContext) -> str:
    """The one kind of object a room has ("a bed"), read with :func:`parse_np`'s checks."""
    t = re.sub(r"^(?:a|an|any|some|the|at least one|one or more) ", "", text.strip())
    t = re.sub(r" (?:in it|in them|inside|in there|present)$", "", t)
    if not t or t in GENERIC_NOUNS:
        raise ParseError(c.q, "say which kind of object")
    np = parse_np(t, c.q)
    if not np.is_plain_kind():
        raise ParseError(c.q, "rooms are told apart by the kinds of object they have: 'How "
                              "many rooms have beds?', 'Is there a room with a sofa and a tv?'")
    return np.concept


def _has_list(text: str, c: ParseContext) -> list[tuple[str, str]]:
    """"both a bed and a tv" / "no beds" / "neither a bed nor a tv" -> [(concept, mode)]."""
    m = re.match(r"^neither (.+?) nor (.+)$", text)
    if m:
        return [(_concept(m.group(1), c), "lacks"), (_concept(m.group(2), c), "lacks")]
    t = re.sub(r"^both ", "", text)
    mode = "has"
    m = re.match(r"^(?:no|not any|not a|not an|zero|none of the) (.+)$", t)
    if m:
        t, mode = m.group(1), "lacks"
    parts = re.split(r" and (?:also )?| as well as | plus ", t)
    return [(_concept(p, c), mode) for p in parts]


def _rooms_having(text: str, c: ParseContext, within: int | None = None,
                  lacking: bool = False) -> int:
    """The rooms (of ``within``, or all) that have what ``text`` lists ("a bed and a tv", "no
    sofa"; every item lacked with ``lacking``)."""
    node = within
    for concept, mode in _has_list(text, c):
        node = c.b.rooms(concept, "lacks" if lacking else mode, within=node)
    return node


def _rooms_sentence(s: str, c: ParseContext) -> Program | None:
    if re.match(r"^(?:how many|what number of|what is the number of|the number of|count the|"
                r"count)(?: of the)? rooms(?: are there| does the (?:house|scene|apartment|home)"
                r" have| do you see| can you see| are in the (?:house|scene|apartment|home)| in "
                r"the (?:house|scene|apartment|home)| in total| are)?$", s):
        return _answer(c, c.b.count_rooms(c.b.rooms(ANY_ROOM, "type")))
    m = re.match(r"^(?:how many|what number of|the number of|count the|count)(?: of the)? rooms "
                 r"(?:are "
                 r"there )?(?:that |which )?(?P<neg>do not |does not |have no |lack |lacks "
                 r"|are without |without |contain no |with no |have not got )?(?:have got "
                 r"|have |has |contain |contains |with |include |includes |hold |holds "
                 r"|feature |features |containing |having |there are with )?(?P<a>.+)$", s)
    if m is None:
        m = re.match(r"^in how many rooms (?:is there|are there|can you find|do you see|can i "
                     r"find|can one find|is|are|do we have|do you find) (?P<a>.+?)(?: found| "
                     r"present| located)?$", s)
        neg = None
    else:
        neg = m.group("neg")
    if m is not None:
        return _answer(c, c.b.count_rooms(_rooms_having(m.group("a"), c, lacking=bool(neg))))
    m = re.match(r"^(?:is there|are there|does the house have|do you see|is there any|does "
                 r"the scene have|can you find) (?:a |an |any )?(?P<room>.+?) (?:with|that has|"
                 r"that have|containing|which has|that contains|where there is|where there are|"
                 r"having|holding|which contains) (?P<a>.+)$", s)
    any_room = m is not None and m.group("room") in ("room", "rooms")
    rt = room_type_of(m.group("room")) if m is not None and not any_room else None
    if any_room or rt is not None:
        # "is there a room with X", "is there a bedroom with a tv"
        node = c.b.rooms(rt, "type") if rt is not None else None
        return _answer(c, c.b.exist_rooms(_rooms_having(m.group("a"), c, node)))
    pats = (r"^(?:what|which) (?:type of |kind of |sort of )?room (?:is|are) (?P<a>.+?) (?:in|"
            r"located in|placed in|found in|standing in|kept in)$",
            r"^(?:what|which) (?:type of |kind of |sort of )?room (?:has|contains|holds|"
            r"includes) (?P<a>.+?)(?: in it)?$",
            r"^in (?:what|which) (?:type of |kind of |sort of )?room (?:is|are|can you find|"
            r"do you find|will i find) (?P<a>.+?)(?: located| placed| found| standing)?$",
            r"^(?:what|which) is the (?:type|kind) of (?:the )?room (?:that has|with|containing|"
            r"where there is|of) (?P<a>.+)$",
            r"^where is (?P<a>.+?)(?: located| placed| found)?$",
            r"^(?:what|which) (?:type of |kind of )?room (?:is|are) (?P<a>.+)$")
    for p in pats:
        m = re.match(p, s)
        if m:
            return _answer(c, c.b.query(obj(c, parse_np(m.group("a"), c.q)), "room_type"))
    return None


# 5. superlatives ---------------------------------------------------------------------------------

def _superlative(s: str, c: ParseContext) -> Program | None:
    of = re.match(r"^(?:which|what) (?:one )?(?:of|among) (?:the |all the |these |those )"
                  r"(?P<kind>[a-z][a-z ]*?) (?P<rest>(?:is|are) .+)$", s)
    if of and not re.search(r" (?:and|or) ", of.group("kind")):
        s = f"which {of.group('kind')} {of.group('rest')}"  # "which of the chairs is ..."
    m = re.match(rf"^(?:what|which|name|identify|tell me|{_SHOW})(?: object| thing| item| one)?"
                 r"(?: is| are| lies| sits| stands)? (?P<rest>.+)$", s)
    if not m:
        return None
    wm = re.match(rf"^(?:what|which) {_GEN}(?P<where>in .+?) is (?:the )?(?P<sup>{_SUP_RE})$", s)
    if wm and _SUP[wm.group("sup")] in ("large", "small"):
        within = objects(c, parse_np(f"object {wm.group('where')}", c.q))
        return _answer(c, c.b.query(c.b.most(_SUP[wm.group("sup")], (), within)))
    rest = " " + m.group("rest") + " "
    sm = re.search(rf" (?:the )?(?:{_GEN})?(?:that is |which is |located )?(?P<sup>{_SUP_RE})"
                   rf" ", rest)
    if not sm:
        return None
    before = re.sub(r"^the |(?: is| are)$", "", rest[:sm.start()].strip()).strip()
    rel = _SUP[sm.group("sup")]
    after = rest[sm.end():].strip()
    after = re.sub(rf"^{_GEN}", "", after + " ").strip()
    after = re.sub(r"^(?:of all|in the whole scene|of them all|overall|among all objects)$",
                   "", after)
    # the kind the superlative picks among: "which chair is closest to the table", "the
    # farthest chair from the dresser", "the largest plant in the kitchen"
    kind = None
    om = re.match(r"^(?:of|among) (?:the |all the |these |those )(?P<kind>[a-z][a-z ]*)$", after)
    if om and before in ("", "the", "object", "thing", "item", "one") and \
            rel in ("large", "small", "left", "right"):  # "which is the largest of the chairs"
        before, after = om.group("kind"), ""
    if before not in ("", "the", "object", "thing", "item", "one"):
        kind = before
    elif not after.startswith(("the ", "a ", "an ", "this ", "that ")):
        km = re.match(r"^(?P<kind>[a-z][a-z ]*?)(?P<rest> (?:to|from|away from|of|in) .+|)$",
                      after)
        if km and km.group("kind").split()[0] not in ("to", "from", "away", "of", "in"):
            kind, after = km.group("kind"), km.group("rest").strip()
    if kind is not None and (kind.split()[0] in ("the", "a", "an") or
                             not re.fullmatch(r"[a-z][a-z ]*", kind)):
        return None
    try:
        within = objects(c, parse_np(kind, c.q)) if kind is not None else None
    except ParseError:  # "what is on top of the largest table": not a superlative question
        return None
    if rel in ("large", "small"):
        if after:  # "in the kitchen", "on the table": where the candidates are
            within = objects(c, parse_np(f"{kind or 'object'} {after}", c.q))
        anchors = ()
    elif rel in ("left", "right"):
        if after:
            return None
        anchors = anchors_for(c, rel, "")
    else:
        if not after:
            raise ParseError(c.q, f"'{sm.group('sup')}' needs an object: '... to the sofa'")
        anchors = anchors_for(c, rel, after)
    return _answer(c, c.b.query(c.b.most(rel, anchors, within)))


def _superlative_identity(s: str, c: ParseContext) -> Program | None:
    """Yes/no superlatives: "is the largest object the bed" -> EQUAL(RELATION_MOST[large](),
    GET_INSTANCE(FILTER[bed]())); "is the tv the closest object to the sofa"; "is the largest
    object a bed" -> EQUAL(RELATION_MOST[large](), RELATION_MOST[large](FILTER[bed]())) (the
    largest object is a bed exactly when it is the largest bed)."""
    m = re.match(r"^(?:is|are) (?P<body>.+)$", s)
    if not m or not re.search(rf"\b(?:{_SUP_RE})\b", m.group("body")):
        return None
    body = m.group("body")
    splits = [(body[:k.start()], body[k.end():]) for k in re.finditer(r" (?=(?:the|a|an) )", body)]
    for left, right in reversed(splits):
        if re.match(rf"^the (?:{_SUP_RE})\b", right):  # "is the tv the closest object to the sofa"
            left, right = right, left
        elif not re.match(rf"^the (?:{_SUP_RE})\b", left):
            continue
        if re.search(rf"\b(?:{_SUP_RE})\b", right):
            continue
        c.b = ProgramBuilder()
        try:
            if _superlative(f"what is {left}", c) is None or c.b.steps[-1].op != "QUERY":
                continue
            node = c.b.steps[-1].inputs[0]  # the RELATION_MOST the query asked about
            most = c.b.steps[node]
            np = parse_np(right, c.q)
            if np.concept is None:  # "the one in the kitchen": which kind is not said
                continue
            if right.startswith(("a ", "an ")):  # a kind: the superlative among that kind
                if not np.is_plain_kind():
                    continue
                k = RELATIONS[most.args[0]].anchors
                pool = most.inputs[0] if len(most.inputs) > k else None
                kind = c.b.filter(np.concept, within=pool)
                other = c.b.most(most.args[0], most.inputs[len(most.inputs) - k:], kind)
            else:
                other = obj(c, np)
        except ParseError:
            continue
        return _answer(c, c.b.equal(node, other))
    return None


# 6. queries ---------------------------------------------------------------------------------------

_QUERY_LEAD = re.compile(
    r"^(?:what|which)(?: kind of| type of| sort of)?(?: object| thing| item)?(?: is| are|"
    r" can be found| can you see| do you see| can i see| lies| sits| stands| rests| is there|"
    r" do we have| has been placed| was placed| could be| would be)? (?P<rest>.+)$|"
    r"^(?:what is the name of|name|identify|what do you call|what is the category of|"
    r"what category is) (?P<rest2>.+)$")


def _support_query(s: str, c: ParseContext) -> Program | None:
    """"What is the lamp on?": of the objects below the lamp, the closest to it (its support;
    the rug under the table it stands on is farther)."""
    m = re.match(r"^(?:what|which object|which thing) (?:is|are) (?P<x>.+?) (?:standing |sitting "
                 r"|resting |lying |placed |kept |put )?(?:on|on top of|upon)$", s)
    if not m:
        return None
    x = obj(c, parse_np(m.group("x"), c.q))
    return _answer(c, c.b.query(c.b.most("close", (x,), within=c.b.relate("below", (x,)))))


def _query(s: str, c: ParseContext) -> Program | None:
    m = _QUERY_LEAD.match(s)
    if not m:
        return None
    rest = m.group("rest") or m.group("rest2")
    rest = re.sub(r" (?:is|are)$", "", rest)
    np = parse_np(rest, c.q)
    return _answer(c, c.b.query(obj(c, np)))


# 7. counts ----------------------------------------------------------------------------------------

_COUNT_LEAD = re.compile(r"^(?:how many|what number of|what is the number of|the number of|"
                         r"(?:(?:could|can|would|will) you )?(?:count the|count all the|"
                         r"count all|count)|what is the count of|"
                         r"number of|what is the total number of|give me the number of|"
                         r"find the number of|what is the amount of|how much) (?P<rest>.+)$")
_COUNT_FILLERS = ("are there", "is there", "do you see", "can you see", "can be seen",
                  "can you find", "can you count", "do you count", "do we have", "can i see",
                  "are visible", "are present", "exist", "there are", "there is", "are",
                  "is", "in total", "altogether", "you can see", "can be found", "are found",
                  "are located", "are placed", "are sitting", "are standing", "are lying",
                  "are kept", "are stored", "have been placed", "have been put", "have been left",
                  "have been set")


def _count(s: str, c: ParseContext) -> Program | None:
    m = _COUNT_LEAD.match(s)
    if not m:
        return None
    rest = re.sub(r"^of (?:the |all the |these |those )", "", m.group("rest"))  # "how many of"
    hm = re.match(r"^(?P<a>.+?) (?:does|do) (?P<r>(?:the|this) .+?) (?:have|contain|hold|"
                  r"include|have in it|have on it|have on top)(?P<on> on (?:it|top))?$", rest)
    if hm:
        word = "on top of" if hm.group("on") else "in"
        rest = f"{hm.group('a')} {word} {hm.group('r')}"
    for f in sorted(_COUNT_FILLERS, key=len, reverse=True):
        rest = re.sub(rf"(?:^| ){re.escape(f)}(?= |$)", "", rest)
    np = parse_np(strip_suffixes(rest.strip()), c.q)
    rt = _plain_room_type(np)
    if rt is not None:  # "how many bedrooms are there?" counts rooms
        return _answer(c, c.b.count_rooms(c.b.rooms(rt, "type")))
    return _answer(c, c.b.count(objects(c, np)))


# 8. existence -------------------------------------------------------------------------------------

_SIZE_TAIL = (rf"(?:really |very )?(?P<size>{alternation(SIZE_WORDS)})(?: (?:object|thing|item|"
              rf"one|piece of furniture)s?| in size)?")
"""A size said after its object ("is the lamp (a) small (one)", "are all the plants small")."""

_EXIST_LEAD = re.compile(
    r"^(?:is there|are there|is there any|are there any|do you see|can you see|can you find|"
    r"can i find|could you find|does there exist|do we have|have you seen|is there at least|"
    r"does the (?:scene|room|house) (?:have|contain|include)|do you notice|can you spot|"
    r"do you spot|are there some|does this (?:scene|room|house) (?:have|contain)|"
    r"is anything|is something|is there anything|is there something|are any|is any|"
    r"does the scene have|would i find|will i find|exists?|can one find|is one able to find|"
    rf"{_SHOW})"
    r" (?P<np>.+)$")


def _plain_room_type(np: NP) -> str | None:
    """The room type a bare noun phrase names ("a kitchen", "bedrooms"), else None."""
    if np.concept and np.size is None and np.room is None and np.relation is None and \
            np.view is None:
        return room_type_of(np.concept)
    return None


def _exist_np(np: NP, c: ParseContext) -> Program:
    rt = _plain_room_type(np)
    if rt is not None:
        return _answer(c, c.b.exist_rooms(c.b.rooms(rt, "type")))
    return _answer(c, c.b.exist(objects(c, np)))


def _exist(s: str, c: ParseContext) -> Program | None:
    m = re.match(rf"^(?:is|are) (?P<a>(?:the|a|an|this|that) .+?) (?:a |an )?{_SIZE_TAIL}$", s)
    if m:
        np = parse_np(m.group("a"), c.q)
        if np.size is None:
            np.size = SIZE_WORDS[m.group("size")]
            return _answer(c, c.b.exist(objects(c, np)))
    m = re.match(r"^(?:does|do) (?P<r>.+?) (?:have|contain|include|hold|has) (?P<a>.+?)"
                 r"(?P<on> on (?:it|top|top of it))?(?: in it| inside)?$", s)
    if m:
        r = m.group("r")
        rt = room_type_of(r)
        if r in WHOLE_SCENE_NOUNS or r in ("we", "you", "i", "they"):
            return _exist_np(parse_np(m.group("a"), c.q), c)
        if rt is not None:
            text = f"{m.group('a')} in the {rt}"
        elif re.match(r"^the room ", r):
            text = f"{m.group('a')} in {r}"
        else:
            text = f"{m.group('a')} {'on top of' if m.group('on') else 'inside'} {r}"
        return _answer(c, c.b.exist(objects(c, parse_np(text, c.q))))
    m = _EXIST_LEAD.match(s)
    if m:
        return _exist_np(parse_np(strip_suffixes(m.group("np")), c.q), c)
    m = re.match(r"^(?:is|are) (?P<np>(?:the|a|an|any|some|this|that) .+)$", s)
    if m:
        return _exist_np(parse_np(m.group("np"), c.q), c)
    return None


_EVERY = re.compile(r"^(?:are|is) (?:all of the|all the|all|every one of the|every|each of the|"
                    r"each) (?P<np>.+)$|^are (?:the|these|those) (?P<kind>[a-z][a-z ]*?) "
                    r"(?:all|each) (?P<rest>.+)$")


def _every(s: str, c: ParseContext) -> Program | None:
    """"Are all the chairs near the table?", "is every lamp on a nightstand?", "are the plants
    all small?": EQUAL(COUNT(those that are), COUNT(all of them)) (yes when there are none)."""
    m = _EVERY.match(s)
    if not m:
        return None
    text = m.group("np") or f"{m.group('kind')} {m.group('rest')}"
    sm = re.match(rf"^(?P<np>.+?) {_SIZE_TAIL}$", text)
    np = parse_np(sm.group("np") if sm else text, c.q)
    if sm:
        np.size = SIZE_WORDS[sm.group("size")]
    if np.concept is None or (np.size, np.relation, np.view) == (None, None, None):
        raise ParseError(c.q, "say what all of them are: 'Are all the chairs near the "
                              "table?', 'Are all the plants small?'")
    every = c.b.count(objects(c, NP(concept=np.concept, room=np.room)))
    return _answer(c, c.b.equal(c.b.count(objects(c, np)), every))


# 0. forms no operator answers, each refused with what can be asked instead ---------------------

_REFUSALS: tuple[tuple[re.Pattern, str], ...] = tuple((re.compile(p), why) for p, why in (
    (r"^(?:is|are|does|do|has|have|can|could) not\b|^(?:is|are) there not\b", NEGATIONS),
    (r"^how (?:big|large|small|tall|high|far|wide|long|deep|heavy|close|near)\b|\bdistances?\b|"
     r"^what size\b|\bhow much space\b|\bdimensions?\b",
     "sizes and distances are compared, not measured: ask 'Is the lamp larger than the bed?' "
     "or 'Which is closer to the bed, the lamp or the chair?'"),
    (r"\bas (?:big|large|small|tall|wide|long) as\b|\bthe same size\b",
     "sizes are compared as larger / smaller ('Is the plant larger than the chair?'); equal "
     "sizes cannot be asked"),
    (r"\b(?:second|third|fourth|fifth|2nd|3rd|4th|5th|next) (?:largest|biggest|smallest|closest|"
     r"nearest|farthest|furthest|leftmost|rightmost)\b",
     "only the first is asked ('What is the largest object?', 'Which chair is closest to the "
     "table?'), not the second or third"),
    (r"\b(?:in front of|behind|opposite|across from|on either side of|at the foot of|at the end "
     r"of|at the back of|to the side of)\b",
     "the relations CLR3D knows are on top of, inside, above, below, close to, far from, "
     "between, larger / smaller, and left / right under a viewpoint ('Viewing the tv from the "
     "sofa, what is on the left?')"),
    (r"^(?:are there|is there|do you see|can you see) (?:more|fewer|less) (?!.* than ).+ or .+$",
     "counts are compared as 'Are there more chairs than tables?'"),
    (r"^where are\b",
     "'where' is asked of one object ('Which room is the bed in?'); 'Show the chairs' highlights "
     "them all"),
    (rf"\b(?:every|each|all(?: the)?) (?:[a-z]+ rooms?|rooms?|(?:{alternation(ROOM_WORDS)})s?)\b",
     "questions about every room are asked as 'How many rooms have no chairs?' (0: every "
     "room has one) or 'How many rooms have chairs?'"),
))


def _refuse_unsupported(s: str, c: ParseContext) -> None:
    """Raise a :class:`ParseError` saying what to ask instead when ``s`` (normalised) has a
    form no operator answers: a negation, a measurement, equal sizes, a rank other than the
    first, a relation CLR3D does not know, a choice between two counts, every room."""
    for pattern, why in _REFUSALS:
        if pattern.search(s):
            raise ParseError(c.q, why)


_SENTENCES: tuple[Callable[[str, ParseContext], "Program | None"], ...] = (
    _which_of_two, _distance_yes_no, _count_compare, _size_compare, _rooms_sentence,
    _superlative_identity, _superlative, _count, _support_query, _query, _every, _exist)


def parse(question: str) -> Program:
    """Parse a question into a program (see the module docstring for what is understood).

    Raises
    ------
    ParseError : the question is outside the grammar; the message gives examples.
    """
    if not isinstance(question, str) or not question.strip():
        raise ParseError(str(question), "the question is empty")
    s = strip_suffixes(normalize(question))
    view = None
    m = _SIDE_OF_VIEW.match(s)
    if m:
        view = (parse_np(m.group("t"), question), parse_np(m.group("v"), question))
        s = f"{m.group('pre')} on the {m.group('side')}"
    for p in _VIEW_PATTERNS if view is None else ():
        m = p.match(s)
        if m:
            view = (parse_np(m.group("t"), question), parse_np(m.group("v"), question))
            s = strip_suffixes(m.group("rest").strip(" ,"))
            break
    viewer = None
    for p in _VIEWER_ONLY if view is None else ():
        m = p.match(s)
        if m:
            viewer = parse_np(m.group("v"), question)
            s = strip_suffixes(m.group("rest").strip(" ,"))
            m = _TARGET_AFTER.match(s)
            if m:  # "from the sofa, which object is furthest right when looking at the tv"
                view, viewer = (parse_np(m.group("t"), question), viewer), None
                s = m.group("rest")
            break
    s, view = _side_of_target(s, view, viewer, question)
    c = ParseContext(ProgramBuilder(), question, view)
    _refuse_unsupported(s, c)
    for sentence in _SENTENCES:
        c.b = ProgramBuilder()
        program = sentence(s, c)
        if program is not None:
            try:
                program.validate()
            except ProgramError as exc:
                raise ParseError(question, f"it reads as an invalid program ({exc})") from None
            return program
    raise ParseError(question, "it does not match any question form")
