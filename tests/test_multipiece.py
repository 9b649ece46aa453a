"""Templates of several connected pieces (a body and a separate skirt or hair piece, a
stray bit): segmentation, marker selection, the Step-B deformation and refine."""

import numpy as np
import pytest
from geom_meshes import box, icosphere
from helpers import asymmetric_subject, background_plate, ball, render_textured, ring_cameras

from meshtrack.errors import MeshtrackError
from meshtrack.geometry.laplacian import connected_components, mixed_voronoi_area
from meshtrack.tracking import segmentation as S
from meshtrack.tracking.deformation import LaplacianDeformer
from meshtrack.tracking.markers import select_markers


def join(*meshes):
    V, F, off = [], [], 0
    for v, f in meshes:
        V.append(np.asarray(v, float))
        F.append(np.asarray(f) + off)
        off += len(v)
    return np.vstack(V), np.vstack(F).astype(np.int64)


def two_pieces():
    """A sphere of 2562 vertices and a box of 258 vertices beside it (about 1:10)."""
    Vb, Fb = box((0.3, 0.2, 0.2), 0.05)
    return join(icosphere(4), (Vb + [2.0, 0.0, 0.0], Fb))


def three_pieces():
    """A sphere (2562 vertices), a small sphere (162) and a 12-vertex icosahedron."""
    V1, F1 = icosphere(2, radius=0.3)
    V2, F2 = icosphere(0, radius=0.05)
    return join(icosphere(4), (V1 + [2.0, 0, 0], F1), (V2 + [0, 2.0, 0], F2))


def check_segmentation(V, F, seg, L):
    """The invariants every segmentation must meet; returns (pieces, patches per piece)."""
    ncomp, comp = connected_components(F, len(V))
    assert seg.labels.shape == (len(V),) and seg.labels.min() == 0 and seg.labels.max() == L - 1
    assert len(seg.candidates) == L and len(seg.sizes) == L
    assert np.array_equal(np.bincount(seg.labels, minlength=L), seg.sizes) and (seg.sizes > 0).all()
    assert seg.candidates.min() >= 0 and seg.candidates.max() < len(V)
    assert np.array_equal(seg.labels[seg.candidates], np.arange(L))  # each inside its patch
    assert len(np.unique(seg.candidates)) == L
    assert S.patches_connected(F, seg.labels).all()  # never straddles pieces
    per_piece = np.array([len(np.unique(seg.labels[comp == c])) for c in range(ncomp)])
    assert (per_piece >= 1).all() and per_piece.sum() == L
    return comp, per_piece


# imbalance bounds, measured 0.145 / 0.095 / 0.75 (the subject's 8-vertex hips box holds 7
# patches of 1-2 vertices: 0.75 is the best there is)
@pytest.mark.parametrize(
    "mesh,L,tol",
    [(two_pieces(), 150, 0.2), (three_pieces(), 60, 0.15), (asymmetric_subject(), 40, 0.75 + 1e-9)],
    ids=["sphere+box", "three", "subject9"],
)
def test_every_piece_gets_its_share_of_non_empty_patches(mesh, L, tol):
    V, F = mesh
    seg = S.segment(V, F, L)
    comp, per_piece = check_segmentation(V, F, seg, L)
    A = np.bincount(comp, weights=mixed_voronoi_area(V, F))
    nvc = np.bincount(comp)
    # the area share, at most the piece's vertices (the subject's 8-vertex torso box has a
    # share of 12.7 and takes 8, its overflow shared by area among the others) ...
    capped = np.zeros(len(A), bool)
    for _ in range(len(A)):
        quota = np.where(capped, nvc, (L - nvc[capped].sum()) * A / A[~capped].sum())
        capped |= quota > nvc
    quota = np.where(capped, nvc, (L - nvc[capped].sum()) * A / A[~capped].sum())
    # ... rounded, at least one: |n - quota| < 1 on every piece the minimum of one did not
    # lift (measured max 0.27 / 0.87 / 0.83)
    lifted = quota < 1
    assert (~lifted & ~capped).sum() >= 2 and np.abs(per_piece - quota)[~lifted].max() < 1.0
    assert (per_piece[lifted] == 1).all() and (per_piece[capped] == nvc[capped]).all()
    assert seg.imbalance <= tol  # per piece, against the piece's own mean patch size
    # pieces of >= 100 vertices: measured at most 0.145 / 0.095 / 0.14
    piece_of = comp[seg.candidates]
    for c in np.flatnonzero(nvc >= 100):
        sz = seg.sizes[piece_of == c]
        assert np.abs(sz - sz.mean()).max() / sz.mean() <= 0.2


def test_a_tiny_piece_is_one_patch_of_its_own():
    V, F = three_pieces()
    seg = S.segment(V, F, 60)  # mean patch of 46 vertices; the icosahedron has 12
    tiny = np.arange(len(V) - 12, len(V))
    assert len(np.unique(seg.labels[tiny])) == 1
    k = seg.labels[tiny[0]]
    assert seg.sizes[k] == 12 and seg.candidates[k] in tiny


def test_patches_per_piece_known_answers():
    comp = np.repeat([0, 1, 2], [1000, 100, 10])
    area = np.ones(len(comp))
    assert S.patches_per_piece(comp, area, 10).tolist() == [8, 1, 1]  # lifted pieces take from the big
    assert S.patches_per_piece(comp, area, 111).tolist() == [100, 10, 1]
    # a piece of zero area (a stray vertex) still gets one; vertex counts cap the share
    area2 = np.r_[np.ones(1000), np.ones(100) * 50, np.zeros(10)]
    # piece 1's share 125 is capped at its 100 vertices, the other 25 go by area to piece 0
    assert S.patches_per_piece(comp, area2, 150).tolist() == [49, 100, 1]
    assert S.patches_per_piece(comp, area2, 150).sum() == 150
    with pytest.raises(MeshtrackError):
        S.patches_per_piece(comp, area, 2)


def test_single_piece_segmentation_is_unchanged():
    """Labels of a connected mesh from the code before multi-piece support (checksums
    recorded with it): the default sequences keep their markers."""
    V, F = icosphere(3)
    seg = S.segment(V, F, 12)
    assert int(np.sum(seg.labels * np.arange(len(V)))) == 1212864
    assert seg.candidates.tolist() == [166, 164, 139, 83, 105, 133, 451, 626, 414, 491, 336, 573]


def test_select_markers_keeps_a_marker_on_every_piece():
    V, F = two_pieces()
    seg = S.segment(V, F, 80)
    comp = connected_components(F, len(V))[1]
    nf = 4
    t = np.arange(nf)[:, None, None]
    motion = V[None] + 0.02 * t * np.array([1.0, 0.0, 0.0])
    box_v = comp == 1
    motion[:, box_v] += 0.3 * t * np.array([0.0, 0.0, 1.0])  # the box flies off ...
    cams = 3

    def inside(k, t, pts):  # ... out of every silhouette
        return pts[:, 0] < 1.5

    sel = select_markers(motion, seg.candidates, inside, cams, tr_tsc=0.2, tr_mov=0.05, components=comp)
    on = comp[sel.markers]
    assert set(on.tolist()) == {0, 1}
    box_cand = comp[seg.candidates] == 1
    assert box_cand.sum() == 2  # the box's area share of 80 (1.99)
    verdicts = np.array(sel.verdict)[box_cand]
    assert (verdicts == "marker: best of its component").sum() == 1
    assert (on == 0).sum() == 78  # every sphere candidate passes


def rigid(X, angle=0.4, t=(0.3, -0.2, 0.5)):
    a = np.array([1.0, 2.0, 0.5])
    a /= np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    return X @ R.T + np.asarray(t)


@pytest.mark.parametrize("remove_global", [True, False])
def test_deformation_of_two_pieces_reproduces_a_rigid_motion(remove_global):
    V, F = two_pieces()
    m = S.segment(V, F, 40).candidates
    d = LaplacianDeformer(V, F, m, remove_global_rotation=remove_global)
    out = d.deform(rigid(V[m])).vertices
    # both Laplacian blocks pinned by their markers (measured 9.1e-13 m)
    assert np.abs(out - rigid(V)).max() < 1e-9
    assert np.abs(d.deform(V[m]).vertices - V).max() < 1e-9


def test_a_piece_without_a_marker_is_reported_not_solved_singular():
    """Its Laplacian block would be singular (constants in the null space): refused."""
    V, F = two_pieces()
    comp = connected_components(F, len(V))[1]
    m = S.segment(V, F, 40).candidates
    with pytest.raises(MeshtrackError, match="hold no marker"):
        LaplacianDeformer(V, F, m[comp[m] == 0])


def test_refine_runs_on_a_two_piece_mesh():
    """refine_alignment (the library entry of the refine stage) on a ball with a small
    separate ball: the true subject has the small one moved by 2 cm."""
    from meshtrack.alignment.refine import refine_alignment
    from meshtrack.evaluation.metrics import overlap_error
    from meshtrack.imaging.flow import compute_flow
    from meshtrack.imaging.render import MeshScene

    Vb, Fb = ball(0.5, 3)
    Vs, Fs = ball(0.15, 2)
    V, F = join((Vb, Fb), (Vs + [0.0, 0.0, 0.75], Fs))
    F = F.astype(np.int32)
    comp = connected_components(F, len(V))[1]
    truth = V.copy()
    truth[comp == 1] += [0.02, 0.0, 0.0]
    cams = list(ring_cameras(6, 160, 160, focal=200.0).values())
    plates, images, sils = [], [], []
    for k, c in enumerate(cams):
        bg = background_plate(c, k)
        img, mask = render_textured(V, truth, F, c, bg)
        plates.append(bg)
        images.append(img)
        sils.append(mask)
    seg = S.segment(V, F, 30)
    assert set(comp[seg.candidates].tolist()) == {0, 1}
    params = {
        "iterations": 3,
        "min_improvement": 0.0,
        "marker_weight": 1.0,
        "dense_weight": 0.1,
        "filter_sigma": 0.03,
        "silhouette_weight": 0.5,
        "tolerance_px": 2.0,
        "camera_tolerance": 1,
        "step": 1.0,
    }
    res = refine_alignment(
        V,
        F,
        cams,
        images,
        sils,
        plates,
        lambda a, b, mask: compute_flow("dis", a, b, None, mask=mask),
        seg.candidates,
        params,
    )
    assert res.vertices.shape == V.shape and np.isfinite(res.vertices).all()
    assert res.iterations >= 1
    assert res.overlap_after < 0.75 * res.overlap_before  # measured 0.0092 -> 0.0058 (level 1: 0.0053)
    err = np.linalg.norm(res.vertices - truth, axis=1) * 1000
    # DIS at full resolution (finest_scale 0, the default); at medium's
    # level 1 the small piece ended 10.0 mm off and the ball moved 0.99 mm
    assert err[comp == 1].mean() < 10.0  # the small piece: 20 -> 5.9 mm
    assert err[comp == 0].mean() < 3.0  # the ball stays put (measured 2.05)
    before = overlap_error([MeshScene(V, F).render(c).mask for c in cams], sils)
    assert res.history[0] == pytest.approx(before) and before > 0
