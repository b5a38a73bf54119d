"""Structure from motion with pycolmap: SIFT extraction, matching, incremental mapping.

pycolmap is imported lazily, only here (and in :mod:`clr3d_core.scene.colmap`, which reads
models). Its working files (``database.db`` and the raw models ``models/N``) go into a work
folder that the caller chooses (``SCENE/.clr3d/poses``); the images are only read.

Conventions of what comes out (:class:`SfmModel`): the reconstruction's own world (arbitrary
rotation, scale and origin), OpenCV camera-to-world poses, and COLMAP pixel coordinates for the
observations (the centre of the top-left pixel is (0.5, 0.5); pixel index = floor(xy)).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import shutil
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import Cancelled, SceneError
from ..jobs import CancelToken, Progress, check, report
from ..scene.colmap import camera_intrinsics
from ..scene.structures import Intrinsics
from .config import PosesConfig

log = logging.getLogger(__name__)

DATABASE_NAME = "database.db"
MODELS_DIR = "models"
SMALL_IMAGE_PX = 160
"""Images up to this size (larger side) are upsampled 4x for SIFT by default, else 2x."""
MIN_RETRY_SECONDS = 5.0
"""A mapping retry starts only with at least this much of the mapping time budget left."""
FIRST_ATTEMPT_SHARE = 0.7
"""The first mapping attempt may use this fraction of the mapping time budget (when retries
are allowed); the retries share the rest."""


@dataclass(frozen=True)
class SfmModel:
    """The largest model that incremental mapping produced, as plain arrays.

    names : registered image names (relative to the image folder), sorted.
    c2w : (n, 4, 4) float64 OpenCV camera-to-world, reconstruction frame, in ``names`` order.
    points : (m, 3) float64 sparse points, reconstruction frame.
    observations : per registered image, ``(xy, idx)``: (k, 2) float64 COLMAP pixel
        coordinates of its keypoints that have a 3D point and (k,) int64 rows of ``points``.
    intrinsics : the (shared) camera as refined by mapping, CLR3D convention.
    reprojection_error_px : mean reprojection error of the model, pixels.
    model_sizes : registered images of every model found, largest first.
    reconstruction : the pycolmap ``Reconstruction`` itself (for writing ``sparse/0``).
    """

    names: tuple[str, ...]
    c2w: np.ndarray
    points: np.ndarray
    observations: tuple[tuple[np.ndarray, np.ndarray], ...]
    intrinsics: Intrinsics
    reprojection_error_px: float
    model_sizes: tuple[int, ...]
    reconstruction: object = field(repr=False, compare=False)
    seconds: dict[str, float] = field(default_factory=dict)


def colmap_camera(k: Intrinsics, refine: bool) -> tuple[str, str]:
    """(COLMAP camera model, parameter string) of the initial camera ``k``.

    A camera whose intrinsics will be refined starts as SIMPLE_RADIAL (one focal length, one
    radial term, COLMAP's default); a known one is PINHOLE. COLMAP's principal point is CLR3D's
    plus 0.5 px (pixel-centre conventions differ).
    """
    cx, cy = k.cx + 0.5, k.cy + 0.5
    if refine:
        f = 0.5 * (k.fx + k.fy)
        return "SIMPLE_RADIAL", f"{f},{cx},{cy},{k.distortion[0]}"
    return "PINHOLE", f"{k.fx},{k.fy},{cx},{cy}"


@contextlib.contextmanager
def _colmap_token(cancel: CancelToken | None) -> Iterator[object]:
    """A ``pycolmap.CancellationToken`` that is cancelled when ``cancel`` is (a watcher thread
    polls it), so that a running extraction, matching or mapping stops early."""
    import pycolmap

    token = pycolmap.CancellationToken()
    if cancel is None:
        yield token
        return
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.2):
            if cancel.cancelled:
                token.cancel()
                return

    thread = threading.Thread(target=watch, name="clr3d-poses-cancel", daemon=True)
    thread.start()
    try:
        yield token
    except InterruptedError:
        if cancel.cancelled:
            raise Cancelled("cancelled") from None
        raise
    finally:
        done.set()
        thread.join()


def _quiet_colmap() -> None:
    import pycolmap

    # glog INFO and WARNING lines of every stage are noise on the CLI; the job logs what counts.
    pycolmap.logging.minloglevel = 2


def matcher_for(cfg: PosesConfig, n_images: int) -> str:
    """The matcher ``cfg`` picks for ``n_images`` images ("exhaustive" or "sequential")."""
    if cfg.matcher != "auto":
        return cfg.matcher
    return "exhaustive" if n_images <= cfg.exhaustive_max_images else "sequential"


def run_sfm(work_dir: Path, image_dir: Path, image_names: Sequence[str], camera: Intrinsics,
            refine_intrinsics: bool, cfg: PosesConfig, progress: Progress | None = None,
            cancel: CancelToken | None = None,
            validate: Callable[[SfmModel], bool] | None = None) -> SfmModel:
    """Extract SIFT features of ``image_names`` (relative to ``image_dir``), match them and map.

    Parameters
    ----------
    work_dir : folder for COLMAP's database and raw models (emptied of them first).
    camera : the initial shared camera (a single camera for every image).
    refine_intrinsics : let bundle adjustment refine focal length and distortion.
    validate : says whether a model is plausible (the job checks it against the depth maps);
        a rejected model is only used when no attempt produced an accepted one.

    Returns the largest accepted model (see :func:`_map`). Raises SceneError when no model
    could be built (too few features or matches: the message says how many images had
    matches).
    """
    import pycolmap

    _quiet_colmap()
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    database = work_dir / DATABASE_NAME
    models = work_dir / MODELS_DIR
    database.unlink(missing_ok=True)
    shutil.rmtree(models, ignore_errors=True)
    models.mkdir()
    n = len(image_names)
    total = n + 2
    seconds: dict[str, float] = {}
    pycolmap.set_random_seed(cfg.seed)

    model_name, params = colmap_camera(camera, refine_intrinsics)
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = model_name
    reader.camera_params = params
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = cfg.num_threads
    sift = extraction.sift
    sift.max_num_features = cfg.max_features
    sift.peak_threshold = cfg.peak_threshold
    sift.edge_threshold = cfg.edge_threshold
    sift.first_octave = (cfg.first_octave if cfg.first_octave is not None
                         else -2 if max(camera.width, camera.height) <= SMALL_IMAGE_PX else -1)
    sift.domain_size_pooling = cfg.domain_size_pooling
    sift.upright = cfg.upright
    report(progress, 0, total, "extracting features")
    t0 = time.perf_counter()
    with _colmap_token(cancel) as token:
        pycolmap.extract_features(database, image_dir, image_names=list(image_names),
                                  camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                                  extraction_options=extraction, device=pycolmap.Device.cpu,
                                  cancellation_token=token)
    check(cancel)
    seconds["extract"] = time.perf_counter() - t0

    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = cfg.num_threads
    matching.sift.max_ratio = cfg.max_ratio
    matching.guided_matching = cfg.guided_matching
    verification = pycolmap.TwoViewGeometryOptions()
    verification.min_num_inliers = cfg.min_inliers
    verification.ransac.random_seed = cfg.seed
    matcher = matcher_for(cfg, n)
    report(progress, 1, total, f"matching ({matcher})")
    t0 = time.perf_counter()
    with _colmap_token(cancel) as token:
        if matcher == "exhaustive":
            pycolmap.match_exhaustive(database, matching_options=matching,
                                      verification_options=verification,
                                      device=pycolmap.Device.cpu, cancellation_token=token)
        else:
            pairing = pycolmap.SequentialPairingOptions()
            pairing.overlap = cfg.sequential_overlap
            pairing.quadratic_overlap = True
            pairing.loop_detection = False  # needs a vocabulary tree, which is not shipped
            pycolmap.match_sequential(database, matching_options=matching,
                                      pairing_options=pairing, verification_options=verification,
                                      device=pycolmap.Device.cpu, cancellation_token=token)
    check(cancel)
    seconds["match"] = time.perf_counter() - t0
    matched = _images_with_matches(database, cfg.min_inliers)

    t0 = time.perf_counter()
    model = _map(database, image_dir, models, n, camera, refine_intrinsics, cfg, validate,
                 progress, cancel)
    seconds["map"] = time.perf_counter() - t0
    if model is None:
        raise SceneError(f"structure from motion found no model: only {matched} of {n} images "
                         f"have an image pair with {cfg.min_inliers} or more verified matches "
                         f"(too little texture or overlap)", image_dir)
    if len(model.model_sizes) > 1:
        log.warning("the capture split into %d models of %s images; the largest is used",
                    len(model.model_sizes), list(model.model_sizes))
    report(progress, total, total, "mapped")
    return dataclasses.replace(model, seconds=seconds)


def _mapping_options(cfg: PosesConfig, refine_intrinsics: bool, strictness: int):
    """Incremental mapping options; ``strictness`` k > 0 multiplies the inlier and
    triangulation-angle thresholds by k + 1 (a retry after an inconsistent model)."""
    import pycolmap

    k = 1 + strictness
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = cfg.num_threads
    options.min_num_matches = cfg.min_inliers
    options.ba_refine_focal_length = refine_intrinsics
    options.ba_refine_extra_params = refine_intrinsics
    options.ba_refine_principal_point = False
    options.ba_global_frames_ratio = cfg.ba_global_ratio
    options.ba_global_points_ratio = cfg.ba_global_ratio
    options.ba_global_max_num_iterations = cfg.ba_global_max_iterations
    options.ba_local_max_num_iterations = cfg.ba_local_max_iterations
    options.mapper.init_min_num_inliers = cfg.init_min_inliers * k
    options.mapper.init_min_tri_angle = cfg.init_min_tri_angle * k
    options.mapper.abs_pose_min_num_inliers = cfg.abs_pose_min_inliers * k
    options.mapper.abs_pose_min_inlier_ratio = 0.1 * k
    options.mapper.abs_pose_refine_focal_length = refine_intrinsics
    options.mapper.abs_pose_refine_extra_params = refine_intrinsics
    tri = cfg.min_tri_angle if strictness == 0 else max(cfg.min_tri_angle, 1.5)
    options.mapper.filter_min_tri_angle = tri
    options.triangulation.min_angle = tri
    options.triangulation.ignore_two_view_tracks = strictness > 0
    return options


def _map(database: Path, image_dir: Path, models: Path, n: int, camera: Intrinsics,
         refine_intrinsics: bool, cfg: PosesConfig,
         validate: Callable[[SfmModel], bool] | None, progress: Progress | None,
         cancel: CancelToken | None) -> SfmModel | None:
    """Incremental mapping, retried while the best model found has fewer than
    ``cfg.retry_below`` of the images; the largest model that ``validate`` accepts wins (the
    largest of all when none is accepted). None when mapping built no model at all.

    COLMAP's result hangs on its initial pair, whose relative pose needs a fair focal length:
    with unknown intrinsics the retries try other focal guesses. A model that ``validate``
    rejects (e.g. one that disagrees with the depth maps) makes the next attempt stricter.
    """
    import pycolmap

    t0 = time.perf_counter()
    focal_retries = [f * max(camera.width, camera.height) for f in cfg.focal_retry_factors]
    attempts = 1 + len(focal_retries) if refine_intrinsics else cfg.mapping_attempts
    best: SfmModel | None = None
    best_valid: SfmModel | None = None
    strictness = 0
    for attempt in range(attempts):
        options = _mapping_options(cfg, refine_intrinsics, strictness)
        options.random_seed = cfg.seed + attempt
        options.mapper.random_seed = cfg.seed + attempt
        if cfg.max_mapping_seconds > 0:
            left = cfg.max_mapping_seconds - (time.perf_counter() - t0)
            if attempt > 0 and left < MIN_RETRY_SECONDS:
                break
            # the first attempt may use most of the budget (a good model of 100 views needs
            # it); a retry its share of what is left (a failing one can be slow)
            share = FIRST_ATTEMPT_SHARE if attempt == 0 else 1.0 / (attempts - attempt)
            options.max_runtime_seconds = int(math.ceil(left * (share if attempts > 1 else 1)))
        if refine_intrinsics and attempt > 0:
            _set_focal(database, focal_retries[attempt - 1])
        out = models / str(attempt)
        out.mkdir()
        registered = [0]
        with _colmap_token(cancel) as token:
            def next_image() -> None:
                registered[0] += 1
                report(progress, 2 + min(registered[0], n), n + 2, "mapping")

            got = pycolmap.incremental_mapping(database, image_dir, out, options=options,
                                               next_image_callback=next_image,
                                               cancellation_token=token)
        check(cancel)
        ranked = sorted(got.values(), key=lambda r: r.num_reg_images(), reverse=True)
        sizes = tuple(int(r.num_reg_images()) for r in ranked)
        rejected = False
        for rec in ranked:
            model = model_from_reconstruction(rec, sizes, image_dir)
            if best is None or len(model.names) > len(best.names):
                best = model
            if validate is None or validate(model):
                if best_valid is None or len(model.names) > len(best_valid.names):
                    best_valid = model
                break
            rejected = True
            log.info("mapping attempt %d: a model of %d images disagrees with the depth maps; "
                     "it is not used", attempt + 1, len(model.names))
        strictness += int(rejected and not refine_intrinsics)
        if best_valid is not None and len(best_valid.names) >= cfg.retry_below * n:
            break
        log.info("mapping attempt %d: best model so far has %d of %d images; trying again",
                 attempt + 1, 0 if best_valid is None else len(best_valid.names), n)
    return best_valid if best_valid is not None else best


def _set_focal(database: Path, focal: float) -> None:
    """Set the focal length of the (single) camera in the database to ``focal`` pixels."""
    import pycolmap

    db = pycolmap.Database.open(str(database))
    try:
        for cam in db.read_all_cameras():
            params = list(cam.params)
            for i in cam.focal_length_idxs():
                params[i] = focal
            cam.params = params
            db.update_camera(cam)
    finally:
        db.close()


def _images_with_matches(database: Path, min_inliers: int) -> int:
    """How many images have at least one verified pair with ``min_inliers`` inliers."""
    import pycolmap

    db = pycolmap.Database.open(str(database))
    try:
        pair_ids, geometries = db.read_two_view_geometries()
        seen: set[int] = set()
        for pair_id, tvg in zip(pair_ids, geometries):
            if len(tvg.inlier_matches) >= min_inliers:
                seen.update(pycolmap.pair_id_to_image_pair(pair_id))
        return len(seen)
    finally:
        db.close()


def model_from_reconstruction(rec, model_sizes: tuple[int, ...], source: Path) -> SfmModel:
    """:class:`SfmModel` arrays of a pycolmap ``Reconstruction`` with one shared camera."""
    if len(rec.cameras) != 1:
        raise SceneError(f"expected one shared camera in the model, found {len(rec.cameras)}",
                         source)
    cam = next(iter(rec.cameras.values()))
    intrinsics = camera_intrinsics(cam.model.name, cam.params, cam.width, cam.height, source)
    point_ids = list(rec.points3D.keys())
    row = {pid: i for i, pid in enumerate(point_ids)}
    points = np.array([rec.points3D[pid].xyz for pid in point_ids],
                      dtype=np.float64).reshape(-1, 3)
    images = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    c2w, observations = [], []
    for im in images:
        cfw = im.cam_from_world
        cfw = cfw() if callable(cfw) else cfw
        w2c = np.vstack([np.asarray(cfw.matrix(), dtype=np.float64), [0.0, 0.0, 0.0, 1.0]])
        c2w.append(np.linalg.inv(w2c))
        xy, idx = [], []
        for p in im.points2D:
            if p.has_point3D() and p.point3D_id in row:
                xy.append(np.asarray(p.xy, dtype=np.float64))
                idx.append(row[p.point3D_id])
        observations.append((np.array(xy, dtype=np.float64).reshape(-1, 2),
                             np.array(idx, dtype=np.int64)))
    return SfmModel(names=tuple(im.name for im in images),
                    c2w=np.array(c2w, dtype=np.float64).reshape(-1, 4, 4), points=points,
                    observations=tuple(observations), intrinsics=intrinsics,
                    reprojection_error_px=float(rec.compute_mean_reprojection_error()),
                    model_sizes=model_sizes, reconstruction=rec)
