"""Offscreen rendering of a prepared scene's labelled mesh (no display, no GPU).

:class:`Camera` (scene frames or orbits), :class:`MeshRenderer` (Open3D ray casting; colour,
concept / instance / room labels, answer highlight, heatmap and depth modes) giving a
:class:`Rendering`, and :func:`picture_with_legend` for a titled picture with its legend.
:func:`best_view` picks the scene frame that sees most of a set of points (each instance alike,
with the points :func:`instance_targets` gives), :func:`overview_view` the one that sees the
most instances;
:mod:`.heat` gives a typed concept's per-vertex relevancy for the heatmap mode; :mod:`.palette`
holds the fixed label colours (shared with the export); :mod:`.bench` is ``clr3d bench render``.
Open3D is imported only when a renderer is built.
"""

from .camera import Camera, look_at
from .picture import picture_with_legend
from .renderer import LAYERS, MODES, MeshRenderer, RenderConfig, Rendering
from .views import best_view, instance_targets, overview_view, visible_counts

__all__ = ["LAYERS", "MODES", "Camera", "MeshRenderer", "RenderConfig", "Rendering",
           "best_view", "instance_targets", "look_at", "overview_view", "picture_with_legend",
           "visible_counts"]
