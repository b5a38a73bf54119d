"""CLR3D core: 3D concept learning and reasoning from multi-view images.

The core never imports Qt. Heavy dependencies (torch, open3d, pycolmap, the text model) are
imported lazily inside the functions that need them, so that ``import clr3d_core`` stays fast.

Stages, one sub-package each: ``scene`` (scene folders), ``datagen`` (procedural houses with
ground truth), and later ``field``, ``features``, ``grounding``, ``segment``, ``reason``,
``render``, ``export``, ``eval``.
"""

__version__ = "0.1.0"
