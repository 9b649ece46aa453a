"""The template's body proportions, triangulations and pieces (synthetic.template)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from synthetic_checks import (
    assert_dataset_passes_check,
    assert_gt_flow_explains_the_images,
    assert_gt_vertices_inside_gt_silhouettes,
)
from test_synthetic import tiny_params

from meshtrack.evaluation.metrics import signed_volume, triangle_quality
from meshtrack.synthetic import synthesize
from meshtrack.synthetic.body import J, build_template, mesh_topology
from meshtrack.synthetic.solid_texture import HAIR, BodyTexture

FACES = 3000


@functools.cache
def tpl(**kw):
    return build_template(faces=FACES, **kw)


def _tpl(**kw):
    return tpl(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in kw.items()})


def _closed_pieces(t):
    piece = t.piece
    for i in range(int(piece.max()) + 1):
        idx = np.flatnonzero(piece == i)
        F = t.faces[np.all(np.isin(t.faces, idx), axis=1)]
        remap = np.full(len(t.vertices), -1)
        remap[idx] = np.arange(len(idx))
        topo = mesh_topology(remap[F], len(idx))
        assert topo["boundary_edges"] == 0 and topo["nonmanifold_edges"] == 0, topo
        assert topo["misoriented_edges"] == 0 and topo["components"] == 1, topo
        assert signed_volume(t.vertices[idx], remap[F]) > 0
    assert mesh_topology(t.faces, len(t.vertices))["components"] == int(piece.max()) + 1


@pytest.mark.parametrize("height", [1.50, 1.95])
def test_height_is_the_measured_extent(height):
    V = _tpl(height=height).vertices
    assert abs(np.ptp(V[:, 2]) - height) < 0.02 * height  # measured 1.50 -> ~0.4 %, 1.95 -> ~0.4 % short


@pytest.mark.parametrize("limbs,head", [(1.1, 1.0), (1.0, 1.25)])
def test_limbs_and_head_keep_the_height(limbs, head):
    V = _tpl(limbs=limbs, head=head).vertices
    assert abs(np.ptp(V[:, 2]) - 1.68) < 0.02 * 1.68


@pytest.mark.slow
def test_build_changes_volume_monotonically():
    vols = [signed_volume(t.vertices, t.faces) for t in (_tpl(build=0.8), _tpl(), _tpl(build=1.35))]
    assert vols[0] < vols[1] < vols[2]
    assert vols[2] > 1.3 * vols[1]  # girth squared on the torso and limbs: measured ~1.5x
    # joints kept
    assert np.allclose(_tpl(build=1.35).skeleton.rest, _tpl().skeleton.rest)


@pytest.mark.slow
def test_limbs_change_arm_span_and_head_its_size():
    def span(t):  # hand tip to hand tip
        return np.ptp(t.vertices[:, 0])

    assert span(_tpl(limbs=0.9)) < span(_tpl()) < span(_tpl(limbs=1.1))

    def head_size(t):
        return np.ptp(t.vertices[t.labels == J["head"]][:, 1])  # front to back

    assert head_size(_tpl(head=1.25)) > 1.15 * head_size(_tpl())


@pytest.mark.slow
def test_default_template_is_todays():
    a, b = _tpl(), build_template(faces=FACES, build=1.0, limbs=1.0, head=1.0, mesh="isotropic", pieces=())
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert not a.piece.any()


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind,irr,lo,hi",
    [
        ("isotropic", 0.5, 0.0, 0.06),
        ("quad", 0.5, 0.3, 2.0),
        ("irregular", 0.0, 0.0, 0.06),
        ("irregular", 1.0, 0.3, 2.0),
    ],
)
def test_mesh_kinds_are_closed_with_their_quality(kind, irr, lo, hi):
    t = _tpl(mesh=kind, irregularity=irr)
    _closed_pieces(t)
    assert abs(len(t.faces) / FACES - 1) < 0.04
    q = float(triangle_quality(t.vertices, t.faces).mean())
    print(kind, irr, "MQLT", q)
    assert lo < q < hi


@pytest.mark.slow
def test_irregularity_raises_the_quality_measure():
    q = [
        float(triangle_quality(t.vertices, t.faces).mean())
        for t in (
            _tpl(mesh="irregular", irregularity=0.0),
            _tpl(mesh="irregular", irregularity=0.5),
            _tpl(mesh="irregular", irregularity=1.0),
        )
    ]
    assert q[0] < q[1] < q[2]


def test_quad_mesh_makes_hands_and_head_finer():
    t = _tpl(mesh="quad")
    e = np.concatenate([t.faces[:, [0, 1]], t.faces[:, [1, 2]]])
    L = np.linalg.norm(t.vertices[e[:, 0]] - t.vertices[e[:, 1]], axis=1)
    lab = t.labels[e[:, 0]]
    fine = np.isin(lab, [J["head"], J["l_wrist"], J["r_wrist"]])
    assert np.median(L[fine]) < 0.8 * np.median(L[~fine])


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["isotropic", "quad"])
def test_hair_piece(kind):
    t = _tpl(mesh=kind, pieces=("hair",))
    _closed_pieces(t)
    share = np.bincount(t.piece) / len(t.vertices)
    assert len(share) == 2 and 0.01 < share[1] < 0.15  # hair cap: measured 0.10 (300 of 3000 faces, the floor)
    assert abs(len(t.faces) / FACES - 1) < 0.04
    assert np.allclose(t.weights.sum(axis=1), 1.0)
    hair = t.piece == 1
    assert t.weights[hair, J["head"]].mean() > 0.9  # skinned to the head
    reg = BodyTexture(t.shape, 0).regions(t.vertices[hair])
    assert (reg == HAIR).mean() > 0.7  # measured 0.77: the rest lie on the cut face, inside the head


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        build_template(faces=FACES, mesh="voronoi")
    with pytest.raises(ValueError):
        build_template(faces=FACES, pieces=["hat"])


@pytest.mark.slow
def test_heavy_quad_hair_dataset_passes_check(tmp_path):
    p = tiny_params(
        frames=4,
        cameras={"count": 4, "resolution": [160, 160]},
        template={"faces": FACES, "mesh": "quad", "build": 1.35, "pieces": ["hair"]},
    )
    seq = synthesize(tmp_path / "heavy", p)
    assert seq.template.piece.max() == 1
    from meshtrack.data.dataset import Dataset

    assert_dataset_passes_check(Dataset(tmp_path / "heavy"), seq)
    # the quad mesh's hand and toe tips are pointed fans of thin triangles: rays through pixel
    # centres miss such a tip by up to 2.2 px at 160x160 (measured; 0.2 % of the vertices > 1 px)
    assert_gt_vertices_inside_gt_silhouettes(Dataset(tmp_path / "heavy"), max_px=2.5)
    assert_gt_flow_explains_the_images(Dataset(tmp_path / "heavy"), seq.p["noise"]["sigma"])
