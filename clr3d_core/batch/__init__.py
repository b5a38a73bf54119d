"""Datasets at scale: fit, prepare and evaluate every scene of a dataset, one task per scene.

* :mod:`.config`: :class:`BatchConfig` (the per-scene work), :class:`ExecutorConfig` (where);
* :mod:`.scenes`: the scene folders of a dataset (and of one split);
* :mod:`.tasks`: :func:`run_scene`, each stage and the check that its outputs are current;
* :mod:`.evaluation`: :func:`evaluate_scene`, cached answers, the dataset-level merge;
* :mod:`.runner`: :func:`run_batch` on Ray (local or a cluster) or sequentially in process;
* :mod:`.outcome`, :mod:`.results`: what happened to each scene, and to the run.

Ray is an optional extra (``pip install 'clr3d[ray]'``), imported only when a run uses it.
"""

from .config import STAGES, BatchConfig, ExecutorConfig
from .evaluation import EvalRow, evaluate_scene, merge_evaluations
from .outcome import SceneOutcome
from .results import BatchResult
from .runner import ray_installed, run_batch, run_scenes
from .scenes import dataset_scenes
from .tasks import run_scene

__all__ = ["BatchConfig", "BatchResult", "EvalRow", "ExecutorConfig", "STAGES", "SceneOutcome",
           "dataset_scenes", "evaluate_scene", "merge_evaluations", "ray_installed", "run_batch",
           "run_scene", "run_scenes"]
