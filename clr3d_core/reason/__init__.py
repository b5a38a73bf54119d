"""Reasoning: programs, operators, relations, the grammar parser and the executor.

* :mod:`.program`: :class:`Program` / :class:`Step` (JSON and text forms, validator);
* :mod:`.operators`: the operator registry (FILTER, GET_INSTANCE, QUERY, COUNT, ...);
* :mod:`.relations`: the 11 relations, the geometric definitions, the back-end registry;
* :mod:`.sceneview`: the scene-view protocol the executor runs on, and a ground-truth view;
* :mod:`.builder`: composing programs in canonical form;
* :mod:`.executor`: :func:`execute` -> answer, trace, highlight;
* :mod:`.lexicon`, :mod:`.phrases`, :mod:`.grammar`: the rule parser, question -> program;
* :mod:`.parsers`: the parser registry (``parse_question(text, parser="grammar")``);
* :mod:`.seq2seq` (+ ``seq2seq_tokens``, ``seq2seq_model``, ``seq2seq_train``): the paper's
  LSTM sequence-to-sequence parser (``parser="lstm"``, shipped weights);
* :mod:`.relation_nets`, :mod:`.relation_train`: the paper's learned relation modules
  (``relations="learned"``, shipped weights);
* :mod:`.qa_lstm`: the "LSTM (question only)" baseline of Table 1;
* :mod:`.baselines`: the Q-type (rand.) / (freq.) baselines of Table 1.
"""

from .builder import ProgramBuilder
from .executor import AmbiguousError, ExecutionError, ExecutionResult, execute
from .parsers import get_parser, parse_question, register_parser
from .program import Program, ProgramError, Step
from .sceneview import GroundTruthView, Instance, Room, SceneView

__all__ = ["AmbiguousError", "ExecutionError", "ExecutionResult", "GroundTruthView", "Instance",
           "Program", "ProgramBuilder", "ProgramError", "Room", "SceneView", "Step", "execute",
           "get_parser", "parse_question", "register_parser"]
