"""The render benchmark's house mesh: labels carried over from the generator's ground truth."""

import argparse

import numpy as np
import pytest

from clr3d_core.render import MeshRenderer
from clr3d_core.render.bench import house_labelled_mesh, room_cameras, run


@pytest.fixture(scope="module")
def house():
    from clr3d_core.datagen.config import HouseConfig
    from clr3d_core.datagen.house import build_house

    return build_house(HouseConfig(level="single-room", seed=1, small_object_density=0.0))


def test_house_mesh_keeps_instances_concepts_rooms_and_colours(house):
    mesh = house_labelled_mesh(house)
    gt = house.ground_truth
    objects = {o.id: o for o in gt.objects}
    ids = set(np.unique(mesh.instance)) - {-1}
    assert ids == set(objects)
    for i in list(ids)[:5]:
        names = {mesh.concept_names[c] for c in np.unique(mesh.concept[mesh.instance == i])}
        assert names == {objects[i].label}
    structures = mesh.instance == -1
    assert {mesh.concept_names[c] for c in np.unique(mesh.concept[structures])} <= \
        {"wall", "floor", "ceiling", "door", "window"}
    expected = np.asarray(house.mesh.colors, np.float64) * 255
    assert np.abs(mesh.colors.astype(float) - expected).max() <= 0.5 + 1e-3
    assert set(np.unique(mesh.room)) == {0}


def test_subdivided_mesh_has_short_edges_and_the_same_labels(house):
    coarse = house_labelled_mesh(house)
    fine = house_labelled_mesh(house, max_edge=0.3)
    assert fine.n_faces > coarse.n_faces
    e = fine.vertices[fine.faces]
    edges = np.linalg.norm(e - np.roll(e, 1, axis=1), axis=2)
    assert edges.max() <= 0.3 + 1e-9
    assert set(np.unique(fine.instance)) == set(np.unique(coarse.instance))
    # a view from the room's middle sees furniture either way, with the same legend
    cam = room_cameras(house, 48, 32)[0]
    a = MeshRenderer(coarse).render(cam, "instance")
    b = MeshRenderer(fine).render(cam, "instance")
    assert a.legend == b.legend
    assert np.abs(a.depth - b.depth).max() < 1e-3


def test_benchmark_reports_every_mode():
    r = run(argparse.Namespace(level="single-room", seed=1, size="32x24", max_edge=None,
                               cameras=2, repeats=1))
    assert r["cameras"] == 2 and r["triangles"] > 0
    assert set(r["ms_per_frame"]) == {"colour", "concept", "instance", "room", "highlight",
                                      "heatmap", "depth"}
