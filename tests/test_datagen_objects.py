"""Procedural object categories: the registry, mesh validity, surfaces, variants, textures."""

import numpy as np
import pytest

from clr3d_core.datagen import appearance as ap
from clr3d_core.datagen import parts
from clr3d_core.datagen.catalog import (CATEGORIES, PLACEMENTS, ROOM_TYPES, build_object,
                                        categories_for)
from clr3d_core.errors import OutputExistsError

REQUIRED = ("chair", "table", "coffee table", "desk", "sofa", "bed", "nightstand", "dresser",
            "cabinet", "bookshelf", "lamp", "tv", "tv stand", "plant", "pillow", "toilet", "sink",
            "bathtub", "refrigerator", "counter", "stove", "microwave", "washing machine",
            "picture", "mirror", "rug", "trash can", "cup", "book", "laptop", "monitor", "clock")
SEEDS = (0, 1, 2, 3)
VARIANTS = [(label, p) for label, spec in CATEGORIES.items() for p in spec.placements]


def _build(label, placement, seed):
    return build_object(label, np.random.default_rng(seed), placement)


def _scene(model):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(model.mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(model.mesh.faces.astype(np.uint32)))
    return scene


def _cast(scene, origins, direction):
    import open3d as o3d

    rays = np.concatenate([origins, np.broadcast_to(direction, origins.shape)],
                          1).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    return hit["t_hit"].numpy(), hit["primitive_ids"].numpy()


def _grid(s, n=3, inset=0.15):
    """(n*n, 2) points inside surface ``s``, away from its edges."""
    fx = np.linspace(inset, 1 - inset, n)
    xs = s.x_min + fx * (s.x_max - s.x_min)
    ys = s.y_min + fx * (s.y_max - s.y_min)
    return np.array([(x, y) for x in xs for y in ys])


# --- the registry ---------------------------------------------------------------------------

def test_registry_holds_the_required_categories_and_no_synonyms():
    assert set(REQUIRED) <= set(CATEGORIES)
    assert len(CATEGORIES) >= 32
    assert "armchair" not in CATEGORIES
    for label, spec in CATEGORIES.items():
        assert spec.label == label
        assert spec.placement in PLACEMENTS and set(spec.placements) <= set(PLACEMENTS)
        assert spec.rooms and set(spec.rooms) <= set(ROOM_TYPES)
        assert len(spec.help) > 15
        if "wall" in spec.placements:
            assert 0.8 < spec.mount_height < 2.3


def test_categories_for_each_placement():
    surface = categories_for("surface")
    assert {"cup", "book", "laptop", "lamp", "plant", "microwave", "monitor", "clock",
            "tv"} <= set(surface)
    assert {"picture", "mirror", "clock", "tv"} <= set(categories_for("wall"))
    assert categories_for("bed") == ["pillow"]
    floor = categories_for("floor")
    assert {"chair", "bed", "lamp", "plant", "rug", "trash can"} <= set(floor)
    assert "cup" not in floor and "picture" not in floor
    with pytest.raises(ValueError, match="placement"):
        categories_for("ceiling")


def test_build_object_rejects_unknown_labels_and_variants():
    with pytest.raises(ValueError, match="known: .*'chair'"):
        build_object("armchair", np.random.default_rng(0))
    with pytest.raises(ValueError, match="no 'wall' variant"):
        build_object("chair", np.random.default_rng(0), "wall")


def test_variants_differ_in_scale():
    floor_lamps = [_build("lamp", "floor", s).size[2] for s in SEEDS]
    table_lamps = [_build("lamp", "surface", s).size[2] for s in SEEDS]
    assert min(floor_lamps) > 1.2 > 0.7 > max(table_lamps)
    assert min(_build("plant", "floor", s).size[2] for s in SEEDS) > \
        max(_build("plant", "surface", s).size[2] for s in SEEDS)
    assert max(_build("clock", "surface", s).size[2] for s in SEEDS) < 0.25
    wall_tv_depth = max(_build("tv", "wall", s).size[1] for s in SEEDS)
    assert wall_tv_depth < 0.08 < min(_build("tv", None, s).size[1] for s in SEEDS)


# --- every category ---------------------------------------------------------------------------

@pytest.mark.parametrize("label,placement", VARIANTS)
def test_meshes_are_valid_and_in_the_local_frame(label, placement):
    for seed in SEEDS:
        m = _build(label, placement, seed)
        v, f, c = m.mesh.vertices, m.mesh.faces, m.mesh.colors
        assert m.label == label
        assert v.ndim == 2 and v.shape[1] == 3 and np.isfinite(v).all()
        assert f.ndim == 2 and f.shape[1] == 3 and f.dtype == np.int64
        assert f.min() >= 0 and f.max() < len(v)
        assert c.shape == v.shape and c.dtype == np.float32 and c.min() >= 0 and c.max() <= 1
        area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                              axis=1) / 2
        assert (area > 1e-10).all()
        lo, hi = m.mesh.bounds()
        assert abs(lo[2]) < 1e-6
        assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-6)
        assert np.allclose(m.size, hi - lo, atol=1e-9)
        assert m.color.shape == (3,) and m.color.min() >= 0 and m.color.max() <= 1
        assert 0.005 <= m.size.min() and m.size.max() < 3.5
        assert len(f) < 3000


@pytest.mark.parametrize("label,placement", VARIANTS)
def test_builds_are_deterministic_and_seeds_vary(label, placement):
    a, b = _build(label, placement, 7), _build(label, placement, 7)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.colors, b.mesh.colors)
    assert a.surfaces == b.surfaces
    models = [_build(label, placement, s) for s in SEEDS]
    sizes = {tuple(np.round(m.size, 4)) for m in models}
    colors = {tuple(np.round(m.color, 4)) for m in models}
    assert len(sizes) > 1 and len(colors) > 1


@pytest.mark.parametrize("label,placement", VARIANTS)
def test_surfaces_lie_on_real_faces_inside_the_footprint(label, placement):
    for seed in SEEDS:
        m = _build(label, placement, seed)
        if not m.surfaces:
            continue
        scene = _scene(m)
        for s in m.surfaces:
            assert s.kind in ("top", "shelf", "bed")
            assert -m.size[0] / 2 - 1e-9 <= s.x_min < s.x_max <= m.size[0] / 2 + 1e-9
            assert -m.size[1] / 2 - 1e-9 <= s.y_min < s.y_max <= m.size[1] / 2 + 1e-9
            assert 0.0 <= s.z <= m.size[2] + 1e-9 and s.height > 0
            xy = _grid(s)
            # from above (a "top" must be open: cast from above the whole object)
            start = m.size[2] + 0.5 if s.kind != "shelf" else s.z + 0.9 * s.height
            origins = np.column_stack([xy, np.full(len(xy), start)])
            t, _ = _cast(scene, origins, (0.0, 0.0, -1.0))
            assert np.allclose(start - t, s.z, atol=2e-3), (label, seed, s)
            if np.isfinite(s.height):
                # the free height ends at a real face above the surface
                origins = np.column_stack([xy, np.full(len(xy), s.z + 1e-3)])
                t, _ = _cast(scene, origins, (0.0, 0.0, 1.0))
                assert np.allclose(s.z + 1e-3 + t, s.z + s.height, atol=2e-3), (label, seed, s)
            else:
                assert s.kind != "shelf"


@pytest.mark.parametrize("label", [lb for lb in CATEGORIES if "wall" in CATEGORIES[lb].placements])
def test_wall_objects_have_a_flat_back_at_plus_y(label):
    for seed in SEEDS:
        m = _build(label, "wall", seed)
        assert m.size[1] < 0.08
        scene = _scene(m)
        cx, cz = 0.0, m.size[2] / 2
        offsets = (-0.15, 0, 0.15)
        pts = np.array([[cx + dx * m.size[0], 1.0, cz + dz * m.size[2]]
                        for dx in offsets for dz in offsets])
        t, _ = _cast(scene, pts, (0.0, -1.0, 0.0))
        assert np.allclose(1.0 - t, m.size[1] / 2, atol=1e-6)


def _front_color(model, z):
    """Colour of the first face hit by a ray from the front (-y) at (x=0, z)."""
    scene = _scene(model)
    t, prim = _cast(scene, np.array([[0.0, -5.0, z]]), (0.0, 1.0, 0.0))
    assert np.isfinite(t[0])
    return model.mesh.colors[model.mesh.faces[prim[0]]].mean(axis=0)


def test_screens_face_minus_y():
    for seed in SEEDS:
        for placement in ("surface", "wall"):
            tv = _build("tv", placement, seed)
            z = tv.size[2] - tv.size[0] * 9 / 32
            assert _front_color(tv, z).mean() < 0.2          # a dark, switched-off screen
        mon = _build("monitor", None, seed)
        assert _front_color(mon, mon.size[2] * 0.75).mean() > 0.2   # a lit desktop


def test_bookshelf_levels_stack_and_fit_books():
    tallest_book = max(_build("book", None, s).size[2] for s in range(20))
    for seed in SEEDS:
        shelves = sorted((s for s in _build("bookshelf", None, seed).surfaces if s.kind == "shelf"),
                         key=lambda s: s.z)
        assert len(shelves) >= 2
        for lower, upper in zip(shelves[:-1], shelves[1:]):
            assert lower.z + lower.height < upper.z
        assert min(s.height for s in shelves) > tallest_book


def test_bed_has_a_pillow_zone_at_the_headboard_end():
    for seed in SEEDS:
        bed = _build("bed", None, seed)
        (zone,) = [s for s in bed.surfaces if s.kind == "bed"]
        assert zone.y_max > bed.size[1] / 4                      # near the headboard at +y
        assert zone.y_max - zone.y_min >= 0.3
        pillow = _build("pillow", None, seed)
        assert pillow.size[0] < zone.x_max - zone.x_min + 0.4


def test_rug_is_a_thin_slab_and_a_house_fits_the_triangle_budget():
    assert all(_build("rug", None, s).size[2] <= 0.012 for s in SEEDS)
    counts = [len(_build(lb, p, 0).mesh.faces) for lb, p in VARIANTS]
    assert 150 * np.mean(counts) < 200_000


# --- primitives and painters -----------------------------------------------------------------

def _signed_volume(mesh):
    v = mesh.vertices[mesh.faces]
    return np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6


def test_primitives_are_closed_and_wound_outwards():
    b = parts.box((0, 0, 0), (1, 2, 3), (0.5, 0.5, 0.5), cell=0.4)
    assert np.isclose(_signed_volume(b), 6.0)
    assert len(b.faces) > 12
    n = 10
    cyl = parts.cylinder(1, 1, 0, 2, 0.5, (1, 0, 0), segments=n, rings=3)
    assert np.isclose(_signed_volume(cyl), n / 2 * 0.25 * np.sin(2 * np.pi / n) * 2)
    tilted = parts.cuboid((0, 0, 1), (0.5, 0.5, 0.5), (0, 0, 1),
                          axes=np.array([[np.cos(0.3), np.sin(0.3), 0],
                                         [-np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]]))
    assert np.isclose(_signed_volume(tilted), 1.0)
    assert _signed_volume(parts.ellipsoid((0, 0, 0), (1, 2, 1), (0, 1, 0))) > 0
    rot = parts.rotated(b, "x", 0.7, (0, 1, 1))
    assert np.isclose(_signed_volume(rot), 6.0)


def test_assemble_recentres_parts_and_surfaces():
    slab = parts.box((1, 1, 0.5), (2, 3, 0.6), (0.2, 0.3, 0.4))
    from clr3d_core.datagen.structures import Surface

    m = parts.assemble("x", [slab], (0.2, 0.3, 0.4), [Surface("top", 0.6, 1.1, 1.9, 1.1, 2.9)])
    assert np.allclose(m.size, (1, 2, 0.1))
    (s,) = m.surfaces
    assert np.isclose(s.z, 0.1) and np.isclose(s.x_min, -0.4) and np.isclose(s.y_max, 0.9)


def test_painters_pattern_and_clip():
    pts = np.array([[0.05, 0.05, 0], [0.15, 0.05, 0], [0.05, 0.15, 0], [0.15, 0.15, 0]])
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    board = ap.checker((1, 1, 1), (0, 0, 0), 0.1)(pts, nrm)
    assert board[:, 0].tolist() == [1, 0, 0, 1]
    grain = ap.wood(np.random.default_rng(0), (0.5, 0.3, 0.2), axis=0, stripe=0.02)
    across = np.column_stack([np.zeros(20), np.linspace(0, 0.4, 20), np.zeros(20)])
    colours = grain(across, np.tile([0.0, 0.0, 1.0], (20, 1)))
    assert colours.min() >= 0 and colours.max() <= 1 and np.ptp(colours[:, 0]) > 0.02
    along = np.column_stack([np.linspace(0, 0.4, 20), np.zeros(20), np.zeros(20)])
    # the grain runs along x: no change along it
    assert np.ptp(grain(along, np.tile([0.0, 0.0, 1.0], (20, 1))), axis=0).max() == 0
    faces = ap.by_face((0, 0, 0), front=(1, 0, 0), top=(0, 1, 0))
    out = faces(np.zeros((3, 3)), np.array([[0, -1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]))
    assert out.tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 0]]
    noisy = ap.noise(np.random.default_rng(1), (0.9, 0.9, 0.9), 0.05, 0.3)
    assert noisy(np.random.default_rng(2).uniform(0, 1, (50, 3)), np.zeros((50, 3))).max() <= 1


# --- the contact sheet -----------------------------------------------------------------------

def test_render_object_keeps_up_at_the_top_and_right_at_the_right():
    from clr3d_core.datagen.catalogsheet import render_object

    red_top = parts.box((-0.2, -0.2, 0.5), (0.2, 0.2, 1.0), (1, 0, 0))
    blue_bottom_left = parts.box((-0.2, -0.2, 0.0), (0.0, 0.2, 0.5), (0, 0, 1))
    green_bottom_right = parts.box((0.0, -0.2, 0.0), (0.2, 0.2, 0.5), (0, 1, 0))
    model = parts.assemble("x", [red_top, blue_bottom_left, green_bottom_right], (1, 0, 0))
    img = render_object(model, 48, 48).astype(int)

    def where(channel):
        mask = (img[..., channel] > 60) & (img.sum(-1) - img[..., channel] < 40)
        return np.argwhere(mask).mean(axis=0)          # (row, column) centre

    red, blue, green = where(0), where(2), where(1)
    assert red[0] < blue[0] and red[0] < green[0]      # up (+z) is at the top
    assert blue[1] < green[1]                          # +x is to the right seen from the front


def test_catalog_sheet_renders_every_variant_and_keeps_existing_files(tmp_path):
    from PIL import Image

    from clr3d_core.datagen.catalogsheet import catalog_sheet, render_object

    img = render_object(_build("chair", None, 0), 48, 40)
    assert img.shape == (40, 48, 3) and img.dtype == np.uint8
    background = np.all(img == img[0, 0], axis=-1)
    assert 0.05 < (~background).mean() < 0.9 and not background[20, 24]
    path = tmp_path / "sheet.png"
    captions = catalog_sheet(path, seed=3, tile=32, columns=8)
    assert len(captions) == len(VARIANTS) and "lamp (floor)" in captions
    with Image.open(path) as sheet:
        assert sheet.size[0] == 8 * 32 and sheet.size[1] >= 32 * (len(VARIANTS) // 8)
    with pytest.raises(OutputExistsError):
        catalog_sheet(path, seed=3, tile=32)
