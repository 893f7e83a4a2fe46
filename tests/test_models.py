"""Hole detection on real CAD models (../shared/data/models), sampled evenly to about 20k points.

Skipped when the models are absent. Featured or not is decided from the mesh itself: a hole
is featured when a sharp mesh edge (faces more than 45° apart) passes within its radius.
"""

import numpy as np
import pytest

import tvfill_rs as tv
from tests.support import shapes
from tests.support.meshes import (
    BLOCK,
    BUNNY,
    FANDISK,
    FANDISK_HOLES,
    boundary_loops,
    distance_to_segments,
    read_mesh,
    sample_evenly,
    sharp_edges,
)
from tvfill_rs.evaluate import distance_to_mesh

pytestmark = pytest.mark.skipif(not FANDISK.exists(), reason="../shared/data/models is absent")


@pytest.fixture(scope="module", params=[FANDISK, BLOCK], ids=["fandisk", "block"])
def model(request):
    vertices, faces = read_mesh(request.param)
    points = sample_evenly(vertices, faces, 20000, np.random.default_rng(7))
    return request.param, vertices, faces, points


def test_uncut_models_have_no_holes(model):
    _, _, _, points = model
    found = tv.detect_holes(points)
    assert found.holes == []
    assert found.borders == []


def test_fandisk_holes_of_the_paper():
    vertices, faces = read_mesh(FANDISK)
    points = sample_evenly(vertices, faces, 20000, np.random.default_rng(7))
    for centre, _ in FANDISK_HOLES.values():
        points = shapes.cut(points, centre, 0.35)
    holes = tv.find_holes(points)
    assert len(holes) == 5
    d = tv.spacing(points)
    for name, (centre, featured) in FANDISK_HOLES.items():
        hole = min(holes, key=lambda h: np.linalg.norm(h.centroid - centre))
        assert np.linalg.norm(hole.centroid - centre) < 0.35, name
        assert hole.kind == "closed", name
        assert hole.featured == featured, name
    ends = {
        name: len(min(holes, key=lambda h: np.linalg.norm(h.centroid - c)).feature_ends)
        for name, (c, _) in FANDISK_HOLES.items()
    }
    # Three edges run into the corner hole V; a short fragment of an edge may add a fourth end.
    assert {k: v for k, v in ends.items() if k != "V"} == {"I": 0, "II": 0, "III": 2, "IV": 2}
    assert ends["V"] in (3, 4)
    assert all(h.radius == pytest.approx(0.35, abs=2 * d) for h in holes)


@pytest.mark.parametrize("sampling", ["vertices", "even 20k"])
def test_fandisk_holes_of_the_paper_filled_on_the_surface(sampling):
    """The paper's Table 3 holes (`benchmarks/table3.py`): every new point on the uncut mesh
    within 0.15 d and within 2 d of its hole: at most 0.110 d on the mesh's own vertices
    (uneven) and 0.106 d on the 20k sample (hole V of both), alike in the file's orientation
    and in 8 random ones."""
    vertices, faces = read_mesh(FANDISK)
    points = (
        vertices
        if sampling == "vertices"
        else sample_evenly(vertices, faces, 20000, np.random.default_rng(0))
    )
    for centre, _ in FANDISK_HOLES.values():
        points = shapes.cut(points, centre, 0.35)
    result = tv.fill_holes(points)
    d = result.field.spacing
    assert len(result.holes) == 5
    for name, (centre, _) in FANDISK_HOLES.items():
        filled = min(result.holes, key=lambda h: np.linalg.norm(h.hole.centroid - centre))
        new = result.points[filled.new_points]
        assert len(new), name
        assert distance_to_mesh(new, vertices, faces).max() <= 0.15 * d, name
        assert np.linalg.norm(new - centre, axis=1).max() <= 0.35 + 2 * d, name


def test_block_holes_on_faces_and_edges():
    vertices, faces = read_mesh(BLOCK)
    points = sample_evenly(vertices, faces, 20000, np.random.default_rng(7))
    d = tv.spacing(points)
    radius = 6 * d
    segments = sharp_edges(vertices, faces)
    to_edge = distance_to_segments(points, segments)
    rng = np.random.default_rng(3)
    # Two centres on faces far from any sharp edge, two at midpoints of long sharp edges.
    flat = points[to_edge > 3 * radius]
    centres = [flat[rng.integers(len(flat))]]
    centres.append(flat[np.argmax(np.linalg.norm(flat - centres[0], axis=1))])
    lengths = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    for s in np.argsort(-lengths)[:: max(1, len(lengths) // 7)][:2]:
        centres.append(segments[s].mean(axis=0))
    cut = points
    for centre in centres:
        cut = shapes.cut(cut, centre, radius)
    holes = tv.find_holes(cut)
    assert len(holes) == len(centres)
    for c, centre in enumerate(centres):
        hole = min(holes, key=lambda h: np.linalg.norm(h.centroid - centre))
        assert np.linalg.norm(hole.centroid - centre) < radius
        assert hole.featured == (c >= 2), c


def test_the_scanner_holes_of_the_stanford_bunny():
    """A real scan, as scanned: each of the five holes its mesh leaves open is found as one
    closed hole, none featured, and nothing is taken for a border (the bunny is closed). Its
    rims have steps of up to 3.8 d, longer than the link: a walk must not break them into open
    halves, which would be taken for borders and left unfilled."""
    vertices, faces = read_mesh(BUNNY)
    detection = tv.detect_holes(vertices)
    assert detection.borders == []
    assert not any(h.featured for h in detection.holes)  # the bunny has no crease
    for rim in boundary_loops(faces):
        found = [h for h in detection.holes if np.isin(rim, h.boundary).mean() >= 0.6]
        assert len(found) == 1 and found[0].kind == "closed"
