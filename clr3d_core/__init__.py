"""CLR3D core: 3D concept learning and reasoning from multi-view images.

The core never imports Qt. Heavy dependencies (torch, open3d, pycolmap, the text model) are
imported lazily inside the functions that need them, so that ``import clr3d_core`` stays fast.

Stages, one sub-package each: ``scene`` (scene folders), ``datagen`` (procedural houses with
ground truth and questions), ``poses`` (structure from motion), ``field`` (the voxel radiance
field), ``features`` (text and pixel features, fusion), ``grounding`` (concepts in the voxel
features), ``segment`` (instances and rooms), ``reason`` (programs, parsers, the executor),
``prepare`` (a scene made ready for questions, and ``ask``), ``render``, ``export``, ``eval``
(benchmarks) and ``batch`` (datasets). The README's "From Python" section shows the path from a
scene folder to an answer, a picture and meshes.
"""

__version__ = "0.1.0"
