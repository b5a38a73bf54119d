"""The ``lseg`` pixel encoder: a small fully-convolutional network whose per-pixel embeddings live
in the MiniLM text space (after LSeg, Li et al. 2022, with MiniLM in place of CLIP's text tower).

Architecture (:class:`PixelEncoder`): a five-stage convolutional encoder (strides 2, 4, 8, 16,
32; each stage a strided 3x3 conv and ``blocks[i]`` residual 3x3 blocks, by default one after the
stem and none in it, every second block dilated by ``dilations[i]``; BatchNorm + ReLU), a
global-context branch (image-wide average pooled features added back at stride 32), and a
feature-pyramid decoder that upsamples back to stride 4 adding 1x1 lateral projections of the
encoder stages (a 3x3 conv after each merge). A 1x1 head maps to D = 384 channels.
``Net.logits`` gives the per-pixel scores against K text embeddings without the D-channel map
(what training uses; the same numbers as ``forward`` then a dot product).
Input: (B, 3, H, W) float RGB in [0, 1] (normalised inside); output: (B, D, ceil(H/4),
ceil(W/4)) embeddings, **L2-normalised** over D.
H and W need not be multiples of 32 (skips are resized to match).

Weights ship as ``assets/models/lseg_pixel_encoder.pt`` (a ``torch.save`` of the state dict,
read with ``torch.load(weights_only=True)``) with ``lseg_pixel_encoder.json`` beside it holding
the :class:`PixelEncoderConfig`, the label vocabulary and the figures of the run that made them.
They are made by ``clr3d train pixel-encoder`` (:mod:`.lseg_train`).

**Input scale.** A convolutional encoder knows objects at the size in pixels it was trained on.
The weights record the focal length of their training frames (``meta["focal_px"]``, pixels; 128
for the shipped ones, fine-tuned on 256 px views with a 90 degree field of view), and
:meth:`PixelEncoder.embed` given a frame's focal length first resizes the image by
``focal_px / focal``, so that a cup spans as many pixels as in training whatever the capture's
resolution. With the weights before them (focal 80, 160 px views; ``clr3d train score DATASET
--split train``), 2D mIoU rises 0.436 -> 0.592 on 210 frames of 14 generated rooms at
96x72 px and 0.459 -> 0.567 on 110 frames of 11 rooms at 256 px; of the scales tried (0.5-2x the
image's size), the training focal length was the best or within 0.01 of it on both.
"""

from __future__ import annotations

import logging
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..options import option
from .extractors import check_image, check_stride, output_size
from .text import DIM

log = logging.getLogger(__name__)

FORMAT = "clr3d-pixel-encoder"
VERSION = 1
WEIGHTS_ENV = "CLR3D_LSEG_WEIGHTS"
"""Environment variable naming other ``.pt`` weights for the ``lseg`` extractor."""

SAME_SCALE = 0.02
"""Input scales within this of 1 are not resized (:meth:`PixelEncoder.input_scale`)."""

MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


def shipped_weights_path(name: str = "lseg_pixel_encoder.pt", env_var: str = WEIGHTS_ENV) -> Path:
    """Shipped weights ``name``: ``$env_var`` if set, else ``assets/models/`` of the source
    tree (a checkout or an editable install), else ``share/clr3d/models/`` of the environment
    (where a wheel installs them). The defaults are the ``lseg`` encoder's; other shipped models
    pass their own file name and variable."""
    env = os.environ.get(env_var)
    if env:
        return Path(env)
    source_tree = Path(__file__).resolve().parents[2] / "assets" / "models" / name
    installed = Path(sys.prefix) / "share" / "clr3d" / "models" / name
    return source_tree if source_tree.is_file() or not installed.is_file() else installed


def _focal_of(meta: object) -> float | None:
    """The ``focal_px`` a weights file's metadata records, None when it records none."""
    focal = meta.get("focal_px") if isinstance(meta, dict) else None
    return float(focal) if focal else None


def recorded_focal(path: str | Path) -> float | None:
    """The training focal length ``focal_px`` the ``.json`` beside weights ``path`` records,
    None when it records none or cannot be read (loading the weights reports that)."""
    from ..model_files import read_metadata

    try:
        return _focal_of(read_metadata(path))
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class PixelEncoderConfig:
    """Shape of a :class:`PixelEncoder` (saved beside its weights)."""

    widths: tuple[int, ...] = option((16, 32, 64, 128, 160), "channels of the five encoder "
                                     "stages (strides 2, 4, 8, 16, 32)")
    decoder_width: int = option(64, "channels of the feature-pyramid decoder")
    blocks: tuple[int, ...] = option((0, 1, 1, 1, 1), "residual 3x3 blocks after the strided "
                                     "conv of each of the five stages")
    dilations: tuple[int, ...] = option((1, 1, 1, 1, 1), "dilation of every second residual "
                                        "block of each stage (context at low resolution "
                                        "without more stride)")
    dim: int = option(384, "embedding width; must equal the text encoder's (MiniLM: 384)")
    temperature: float = option(0.07, "softmax temperature T of the per-pixel classifier "
                                      "(logits = pixel . text / T)")

    def __post_init__(self) -> None:
        if len(self.widths) != 5 or min(self.widths) < 1:
            raise InputError(f"widths must be five positive channel counts, got {self.widths}")
        if len(self.blocks) != 5 or min(self.blocks) < 0:
            raise InputError(f"blocks must be five block counts >= 0, got {self.blocks}")
        if len(self.dilations) != 5 or min(self.dilations) < 1:
            raise InputError(f"dilations must be five values >= 1, got {self.dilations}")
        if self.decoder_width < 1 or self.dim < 1 or not self.temperature > 0:
            raise InputError("decoder_width, dim and temperature must be positive")

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("widths", "blocks", "dilations"):
            d[k] = list(getattr(self, k))
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PixelEncoderConfig":
        names = ("widths", "decoder_width", "blocks", "dilations", "dim", "temperature")
        known = {k: d[k] for k in names if k in d}
        for k in ("widths", "blocks", "dilations"):
            if k in known:
                known[k] = tuple(int(w) for w in known[k])
        return cls(**known)


def _build_module(cfg: PixelEncoderConfig):
    """The torch module for ``cfg`` (torch imported here, lazily)."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    def conv_bn(cin, cout, stride=1, k=3, dilation=1):
        return nn.Sequential(nn.Conv2d(cin, cout, k, stride, dilation * (k // 2), dilation,
                                       bias=False),
                             nn.BatchNorm2d(cout), nn.ReLU(inplace=True))

    class Residual(nn.Module):
        def __init__(self, c, dilation=1):
            super().__init__()
            self.a = conv_bn(c, c, dilation=dilation)
            self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, dilation, dilation, bias=False),
                                   nn.BatchNorm2d(c))

        def forward(self, x):
            return F.relu(x + self.b(self.a(x)))

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            w = cfg.widths
            cin = (3,) + tuple(w[:-1])
            # By default the stride-2 stem has no residual block: at half resolution it would
            # cost more than all later stages together.
            self.stages = nn.ModuleList(
                nn.Sequential(conv_bn(ci, co, stride=2),
                              *(Residual(co, cfg.dilations[i] if j % 2 else 1)
                                for j in range(cfg.blocks[i])))
                for i, (ci, co) in enumerate(zip(cin, w)))
            self.context = nn.Sequential(nn.Conv2d(w[4], w[4], 1), nn.ReLU(inplace=True))
            d = cfg.decoder_width
            self.lateral = nn.ModuleList(nn.Conv2d(c, d, 1) for c in w[1:])
            self.smooth = nn.ModuleList(conv_bn(d, d) for _ in w[1:4])
            self.head = nn.Conv2d(d, cfg.dim, 1)
            self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
            self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)

        def decode(self, rgb):
            """(B, 3, H, W) -> (B, decoder_width, ceil(H/4), ceil(W/4)) features before the
            head."""
            x = ((rgb - self.mean) / self.std).contiguous(memory_format=torch.channels_last)
            feats = []
            for stage in self.stages:
                x = stage(x)
                feats.append(x)
            top = feats[4] + self.context(feats[4].mean((2, 3), keepdim=True))
            y = self.lateral[3](top)
            for i in (2, 1, 0):  # strides 16, 8, 4
                skip = self.lateral[i](feats[i + 1])
                y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
                y = self.smooth[i](y + skip)
            return y

        def forward(self, rgb):
            return F.normalize(self.head(self.decode(rgb)), dim=1)

        def logits(self, rgb, text, temperature: float):
            """``forward(rgb) . text / temperature`` per pixel, (B, K, h, w), without making
            the D-channel map: with the head e = W y + b, e . t = y . (W^T t) + b . t and
            |e|^2 = y^T (W^T W) y + 2 (W^T b) . y + b . b, all at decoder width."""
            y = self.decode(rgb)
            w = self.head.weight[:, :, 0, 0]                       # (D, C)
            b = self.head.bias                                     # (D,)
            dots = torch.einsum("bchw,kc->bkhw", y, text @ w) + (text @ b)[None, :, None, None]
            gram_y = torch.einsum("bchw,cd->bdhw", y, w.T @ w)
            sq = (y * gram_y).sum(1) + 2.0 * torch.einsum("bchw,c->bhw", y, w.T @ b) + b @ b
            return dots / (sq.clamp_min(1e-24).sqrt()[:, None] * temperature)

    # Channels-last (NHWC) weights and activations: oneDNN's convolutions run faster on them
    # than on NCHW. Measured in one process, the two layouts interleaved, one thread, a
    # one-thread benchmark on the other core (twenty-first session): embedding a 256 px frame
    # 28 -> 19 ms and 37 -> 25 ms; a training step of 6 crops 91 -> 76 ms at 112 px and
    # 287 -> 236 ms at 180 px. A whole training run gains less than that, or the host's speed
    # hides it: two threads gave 11.4 steps/s at 112 px and 5.9 at 180 px (the eighth and
    # fifteenth sessions' NCHW runs: 13.1 with two threads, 5.9 with one; see
    # assets/models/README.md). Outputs match NCHW's to float rounding (the shipped weights:
    # at most 2e-7 per embedding component); saved state dicts are contiguous
    # (:func:`~clr3d_core.model_files.save_model_files`).
    return Net().to(memory_format=torch.channels_last)


class PixelEncoder:
    """A :class:`PixelEncoderConfig` and its torch module (``.module``)."""

    stride = 4
    """Output resolution is 1/stride of the input."""

    def __init__(self, cfg: PixelEncoderConfig | None = None, vocabulary: tuple[str, ...] = (),
                 meta: dict | None = None) -> None:
        self.cfg = cfg or PixelEncoderConfig()
        self.module = _build_module(self.cfg)
        self.vocabulary = tuple(vocabulary)
        self.meta = dict(meta or {})

    @property
    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.module.parameters())

    def forward(self, rgb):
        """(B, 3, H, W) float [0, 1] tensor -> (B, D, ceil(H/4), ceil(W/4)) unit embeddings."""
        return self.module(rgb)

    @property
    def focal_px(self) -> float | None:
        """The focal length (pixels) of the frames these weights were trained on, None when
        their file does not say (then images are embedded at their own size)."""
        return _focal_of(self.meta)

    def input_scale(self, focal: float | None) -> float:
        """The factor :meth:`embed` resizes an image taken at focal length ``focal`` (pixels)
        by: ``focal_px / focal``, 1 when either is unknown or the two are within
        :data:`SAME_SCALE`."""
        if not focal or self.focal_px is None:
            return 1.0
        scale = self.focal_px / float(focal)
        return 1.0 if abs(scale - 1.0) <= SAME_SCALE else scale

    def embed(self, image: np.ndarray, out_hw: tuple[int, int] | None = None,
              focal: float | None = None) -> np.ndarray:
        """Embeddings of one image.

        image : (H, W, 3) uint8 RGB.
        out_hw : size (h, w) of the returned map (bilinear resampling, then re-normalised); None
            keeps the network's 1/4 resolution of the (H, W) image.
        focal : the camera's focal length in pixels (fx); the image is first resized by
            :meth:`input_scale` (bilinear, antialiased when shrinking, at least 32 px a side;
            see the module docstring).
        Returns (h, w, D) float32, L2-normalised per pixel.
        """
        import torch
        from torch.nn import functional as F

        image = check_image(image)
        x = torch.from_numpy(image.copy()).permute(2, 0, 1)[None].float() / 255.0
        scale = self.input_scale(focal)
        if scale != 1.0:
            height, width = image.shape[:2]
            size = (max(round(height * scale), 32), max(round(width * scale), 32))
            x = F.interpolate(x, size=size, mode="bilinear", align_corners=False,
                              antialias=scale < 1.0)
            if out_hw is None:
                out_hw = output_size(height, width, self.stride)
        self.module.eval()
        with torch.no_grad():
            y = self.module(x)
            if out_hw is not None and tuple(out_hw) != tuple(y.shape[-2:]):
                y = F.normalize(F.interpolate(y, size=tuple(out_hw), mode="bilinear",
                                              align_corners=False), dim=1)
        return y[0].permute(1, 2, 0).contiguous().numpy().astype(np.float32)

    # -- files ---------------------------------------------------------------------------------

    def save(self, path: str | Path, overwrite: bool = False) -> tuple[Path, Path]:
        """Write ``path`` (.pt state dict) and ``path.with_suffix('.json')`` atomically
        (:func:`~clr3d_core.model_files.save_model_files`: OutputExistsError when either exists
        and ``overwrite`` is false)."""
        from ..model_files import save_model_files

        return save_model_files(self.module, path, {
            "format": FORMAT, "version": VERSION, "config": self.cfg.to_dict(),
            "vocabulary": list(self.vocabulary), **self.meta}, overwrite)


def load_pixel_encoder(path: str | Path | None = None) -> PixelEncoder:
    """Read weights written by :meth:`PixelEncoder.save`
    (:func:`~clr3d_core.model_files.read_model_files`, ``torch.load(weights_only=True)``).

    path : the ``.pt`` file; None uses :func:`shipped_weights_path`. The ``.json`` beside it
        gives the config. Raises InputError naming the file when either is missing or wrong.
    """
    from ..model_files import load_state, read_model_files

    path = Path(path) if path is not None else shipped_weights_path()
    meta, state = read_model_files(path, FORMAT, VERSION, "train them with 'clr3d train "
                                   "pixel-encoder DATASET' or pass another path")
    cfg = PixelEncoderConfig.from_dict(meta.get("config", {}))
    extra = {k: v for k, v in meta.items() if k not in ("format", "version", "config",
                                                          "vocabulary")}
    enc = PixelEncoder(cfg, tuple(meta.get("vocabulary", ())), extra)
    load_state(enc.module, state, path)
    enc.module.eval()
    return enc


_LOADED: dict[str, PixelEncoder] = {}


class LsegExtractor:
    """The ``lseg`` pixel feature extractor: a trained :class:`PixelEncoder`.

    Parameters
    ----------
    weights : the ``.pt`` file (its ``.json`` beside it); None: :func:`shipped_weights_path`.
        Loaded once per process and path.
    stride : output map size (ceil(H / stride), ceil(W / stride)); the network computes at
        stride 4 and is resampled bilinearly (then re-normalised) to other strides.
    text_encoder : something with ``encode(words) -> (n, 384)``; the default MiniLM if None.
    """

    name = "lseg"
    needs_ground_truth = False

    def __init__(self, weights: str | Path | None = None, stride: int = 2,
                 text_encoder=None) -> None:
        path = Path(weights) if weights is not None else shipped_weights_path()
        key = str(path.resolve())
        if key not in _LOADED:
            _LOADED[key] = load_pixel_encoder(path)
        self.encoder = _LOADED[key]
        self.dim = self.encoder.cfg.dim
        if self.dim != DIM:
            raise InputError(f"these weights make {self.dim}-d features; the text encoder's are "
                             f"{DIM}-d", path)
        self.stride = check_stride(stride)
        self._text = text_encoder
        self._logged_focals: set[float] = set()

    @property
    def vocabulary(self) -> tuple[str, ...]:
        """The labels the encoder was trained on."""
        return self.encoder.vocabulary

    def text_embeddings(self, words) -> np.ndarray:
        """(n, 384) float32 unit MiniLM embeddings: the space the encoder was trained into."""
        if self._text is None:
            from .text import default_text_encoder

            self._text = default_text_encoder()
        return self._text.encode(list(words))

    def extract(self, image: np.ndarray, frame=None, scene=None) -> np.ndarray:
        """image (H, W, 3) uint8 -> (ceil(H / stride), ceil(W / stride), 384) float32 unit
        features. ``frame`` (a :class:`~clr3d_core.scene.structures.Frame`) gives the focal
        length the image is rescaled by (:meth:`PixelEncoder.embed`); without it the image is
        embedded at its own size. ``scene`` is not needed."""
        image = check_image(image)
        focal = frame.intrinsics.fx if frame is not None else None
        scale = self.encoder.input_scale(focal)
        if scale != 1.0 and focal not in self._logged_focals:
            self._logged_focals.add(focal)
            log.info("lseg: frames with focal length %.1f px are resized by %.3f to the %.1f px "
                     "the encoder was trained at", focal, scale, self.encoder.focal_px)
        return self.encoder.embed(image, output_size(*image.shape[:2], self.stride), focal)
