"""The offscreen renderer: analytic hits and depths, every mode, highlight, legends, hiding."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.render import MODES, Camera, MeshRenderer, RenderConfig, picture_with_legend
from clr3d_core.render.camera import look_at
from clr3d_core.render.palette import BACKGROUND_RGB

from render_meshes import NAMES, mesh_of, room_mesh


@pytest.fixture(scope="module")
def room():
    mesh = room_mesh()
    return mesh, MeshRenderer(mesh)


@pytest.fixture(scope="module")
def overview():
    return Camera.orbit((3.0, 1.5, 0.5), 5.0, -90.0, 35.0, 64, 48)


def _instances(renderer, rendering):
    v = rendering.vertex
    return np.where(v >= 0, renderer.mesh.instance[np.maximum(v, 0)], -2)


def test_unit_cube_hits_and_depth_are_where_the_geometry_says():
    mesh = mesh_of([((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5), (200, 100, 50), "chair", 0, 0)], NAMES)
    f, size = 32.0, 64
    K = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1]])
    cam = Camera(K, look_at((0.0, -3.0, 0.0), (0.0, 0.0, 0.0)), size, size)
    out = MeshRenderer(mesh).render(cam, "depth")
    # the front face (y = -0.5, 2.5 m away) spans +-0.5 m, i.e. +-6.4 px about the centre
    u = np.arange(size) - (size - 1) / 2
    inside = np.abs(u) < f * 0.5 / 2.5
    expected = inside[:, None] & inside[None, :]
    np.testing.assert_array_equal(out.hit, expected)
    np.testing.assert_allclose(out.depth[expected], 2.5, atol=1e-5)
    assert np.all(out.depth[~expected] == 0)
    # the nearest vertex of every hit is a corner of the front face
    assert np.allclose(mesh.vertices[out.vertex[expected], 1], -0.5)
    assert np.all(out.vertex[~expected] == -1)
    assert np.all(out.image[~expected] == BACKGROUND_RGB)


def test_colour_mode_interpolates_vertex_colours_and_shades(room, overview):
    mesh, r = room
    out = r.render(overview, "colour")
    inst = _instances(r, out)
    sofa = out.image[inst == 3].astype(float)
    assert len(sofa) > 20
    # the blue sofa stays blue, darkened by shading but never brighter than its colour
    assert np.all(sofa[:, 2] > sofa[:, 0]) and sofa[:, 2].max() <= 200 + 1
    # a face seen head-on is lit more than one seen at a grazing angle
    assert len(np.unique(sofa[:, 2])) > 1


def test_every_mode_gives_a_distinct_picture(room, overview):
    mesh, r = room
    heat = np.clip(mesh.vertices[:, 0] / 6.0, 0.0, 1.0)
    images = {m: r.render(overview, m, highlight=(0, 3), heat=heat).image for m in MODES}
    for a in MODES:
        for b in MODES:
            if a < b:
                assert np.abs(images[a].astype(int) - images[b].astype(int)).sum() > 0, (a, b)


def test_highlight_lights_and_outlines_the_instance_and_dims_the_rest(room, overview):
    mesh, r = room
    colour = r.render(overview, "colour")
    lit = r.render(overview, "highlight", highlight=(3,))
    inst = _instances(r, colour)
    sofa, rest = inst == 3, (inst >= -1) & (inst != 3)
    diff = np.abs(lit.image.astype(int) - colour.image.astype(int)).sum(-1)
    assert (diff[sofa] > 0).mean() > 0.9
    luminance = lambda im: im.astype(float) @ (0.299, 0.587, 0.114)  # noqa: E731
    assert luminance(lit.image)[rest].mean() < 0.7 * luminance(colour.image)[rest].mean()
    # the outline: pixels just outside the sofa take the sofa's instance colour
    sofa_rgb = np.array(r.label_color("instance", 3))
    outline = np.all(lit.image == sofa_rgb, -1)
    assert outline[~sofa].sum() > 0 and outline[sofa].sum() > 0
    from scipy import ndimage

    near = ndimage.binary_dilation(sofa, np.ones((3, 3), bool), iterations=2)  # radius 2
    assert not outline[~near].any()
    assert [name for name, _ in lit.legend] == ["sofa 3"]
    # nothing highlighted: everything dimmed, no legend
    none = r.render(overview, "highlight")
    assert none.legend == () and luminance(none.image)[sofa].mean() < \
        luminance(colour.image)[sofa].mean()


def test_touching_highlighted_instances_keep_an_edge_between_them(room, overview):
    mesh, r = room
    out = r.render(overview, "highlight", highlight=(0, 1))
    inst = _instances(r, out)
    edge0 = np.all(out.image == r.label_color("instance", 0), -1)
    edge1 = np.all(out.image == r.label_color("instance", 1), -1)
    assert edge0.any() and edge1.any()
    assert [n for n, _ in out.legend] == ["chair 0", "chair 1"]
    assert set(np.unique(inst[edge1])) <= {-2, -1, 0, 1, 2}


def test_label_legends_list_exactly_the_visible_labels(room):
    mesh, r = room
    # looking at the sofa from close by: only the sofa (and floor/wall) are seen
    close = Camera(np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]]),
                   look_at((4.8, 0.6, 1.2), (4.8, 2.25, 0.4)), 64, 48)
    for layer in ("concept", "instance", "room"):
        for cam in (close, Camera.orbit((3.0, 1.5, 0.5), 5.0, -90.0, 35.0, 64, 48)):
            out = r.render(cam, layer)
            labels = getattr(mesh, layer)[out.vertex[out.hit]]
            seen = sorted({int(k) for k in labels if k >= 0})
            assert [name for name, _ in out.legend] == [r.label_name(layer, k) for k in seen]
            for (name, rgb), k in zip(out.legend, seen):
                assert rgb == r.label_color(layer, k)
    out = r.render(close, "instance")
    assert [n for n, _ in out.legend] == ["sofa 3"]
    assert [n for n, _ in r.render(close, "concept").legend] == ["floor", "wall", "sofa"]


def test_label_colours_are_fixed_and_unlabelled_is_grey(room, overview):
    mesh, r = room
    a = r.render(overview, "instance")
    b = MeshRenderer(room_mesh(), RenderConfig(label_shading=0.0)).render(overview, "instance")
    inst = _instances(r, b)
    np.testing.assert_array_equal(b.image[inst == 2][0], r.label_color("instance", 2))
    assert np.all(b.image[inst == -1] == (150, 150, 150))
    assert a.legend == b.legend


def test_hidden_layers_vanish_and_show_what_is_behind(room, overview):
    mesh, r = room
    full = r.render(overview, "instance")
    sofa = _instances(r, full) == 3
    gone = r.render(overview, "instance", hidden=[("instance", 3)])
    assert not (_instances(r, gone) == 3).any()
    assert "sofa 3" not in [n for n, _ in gone.legend]
    # behind the sofa lies the floor, farther away, or nothing
    behind = gone.depth[sofa]
    assert np.all((behind > full.depth[sofa]) | (behind == 0)) and (behind > 0).any()
    # hiding a concept by name or by index is the same; the wall leaves background
    by_name = r.render(overview, "concept", hidden=[("concept", "wall")])
    by_index = r.render(overview, "concept", hidden=[("concept", NAMES.index("wall"))])
    np.testing.assert_array_equal(by_name.image, by_index.image)
    assert "wall" not in [n for n, _ in by_name.legend]
    assert (np.all(by_name.image == BACKGROUND_RGB, -1).sum()
            > np.all(full.image == BACKGROUND_RGB, -1).sum())
    rooms = r.render(overview, "room", hidden=[("room", 1)])
    assert [n for n, _ in rooms.legend] == ["room 0"]
    with pytest.raises(InputError, match="hidden layer"):
        r.render(overview, "colour", hidden=[("colour", 1)])
    with pytest.raises(InputError, match="not in the mesh"):
        r.render(overview, "colour", hidden=[("concept", "bed")])


def test_heatmap_overlays_only_where_there_is_heat(room, overview):
    mesh, r = room
    heat = (mesh.instance == 3).astype(np.float32)
    colour = r.render(overview, "colour")
    hot = r.render(overview, "heatmap", heat=heat)
    inst = _instances(r, colour)
    # the sofa's vertices are all hot: its pixels turn towards red-yellow
    assert np.all(hot.image[inst == 3, 0] > colour.image[inst == 3, 0])
    far = (inst == 0) | (inst == 1)
    np.testing.assert_array_equal(hot.image[far], colour.image[far])
    with pytest.raises(InputError, match="heat"):
        r.render(overview, "heatmap")
    with pytest.raises(InputError, match="per mesh vertex"):
        r.render(overview, "heatmap", heat=np.zeros(3))
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        r.render(overview, "heatmap", heat=np.full(mesh.n_vertices, 2.0))


def test_depth_mode_ramps_from_near_to_far(room, overview):
    mesh, r = room
    out = r.render(overview, "depth")
    d = out.depth[out.hit]
    assert d.min() > 0 and len(out.legend) >= 2
    ticks = [float(name.split()[0]) for name, _ in out.legend]
    assert ticks == sorted(ticks) and ticks[0] >= d.min() - 0.1 and ticks[-1] <= d.max() + 0.1


def test_bad_arguments_are_refused(room, overview):
    mesh, r = room
    with pytest.raises(InputError, match="unknown render mode"):
        r.render(overview, "x-ray")
    with pytest.raises(InputError, match="Camera"):
        r.render("frame 0")
    with pytest.raises(InputError, match="LabelledMesh"):
        MeshRenderer(object())


def test_picture_with_legend_adds_a_title_and_a_legend_strip(room, overview):
    mesh, r = room
    out = r.render(overview, "instance")
    plain = picture_with_legend(r.render(overview, "colour"))
    assert plain.shape == out.image.shape  # no legend, no title: just the picture
    pic = picture_with_legend(out)
    titled = picture_with_legend(out, title="How many chairs are there? -> 2")
    assert pic.shape[1] == titled.shape[1] == 64 and titled.shape[0] > pic.shape[0] > 48
    top = titled.shape[0] - pic.shape[0]
    np.testing.assert_array_equal(titled[top:top + 48], out.image)
    np.testing.assert_array_equal(pic[:48], out.image)
    # each legend swatch's colour appears in the strip
    strip = pic[48:].reshape(-1, 3)
    for _, rgb in out.legend:
        assert np.all(strip == rgb, -1).any()


def test_outline_runs_onto_the_background():
    mesh = mesh_of([((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5), (200, 100, 50), "chair", 4, 0)], NAMES)
    r = MeshRenderer(mesh)
    cam = Camera.orbit((0, 0, 0), 3.0, -90.0, 20.0, 48, 48)
    out = r.render(cam, "highlight", highlight=(4,))
    edge = np.all(out.image == r.label_color("instance", 4), -1)
    assert edge[~out.hit].any() and edge[out.hit].any()
    assert np.all(out.image[~out.hit & ~edge] == BACKGROUND_RGB)


def test_an_empty_mesh_renders_background():
    from clr3d_core.prepare.structures import LabelledMesh

    empty = LabelledMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3), np.uint8),
                         np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64), ())
    r = MeshRenderer(empty)
    cam = Camera.orbit((0, 0, 0), 2.0, 0.0, 0.0, 16, 12)
    for mode in ("colour", "instance", "highlight", "depth"):
        out = r.render(cam, mode, highlight=(1,))
        assert not out.hit.any() and out.legend == ()
        assert np.all(out.image == BACKGROUND_RGB)
