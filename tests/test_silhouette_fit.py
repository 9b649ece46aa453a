import numpy as np
from helpers import ball, ring_cameras

from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene
from meshtrack.imaging.sampling import signed_distance
from meshtrack.tracking.rim_constraints import rim_constraints
from meshtrack.tracking.sceneflow import solve_scene_flow


def setup(shift):
    cams = list(ring_cameras(6, 400, 300, focal=400.0).values())
    V, F = ball(radius=0.4, subdivisions=4)
    truth = [MeshScene(V, F).render(c).mask for c in cams]
    X = V + shift
    renders = [MeshScene(X, F).render(c) for c in cams]
    lines = rim_constraints(
        X, vertex_normals(X, F), cams, renders, [signed_distance(m, precise=False) for m in truth], weight=1.0
    )
    return cams, V, F, X, lines


def test_signed_distance_convention():
    m = np.zeros((9, 9), bool)
    m[3:6, 3:6] = True
    s = signed_distance(m, precise=False)
    assert s[4, 4] < 0 and s[3, 4] == -0.5 and s[2, 4] == 0.5 and s[0, 4] == 2.5


def test_no_pull_when_the_model_fits():
    cams, V, F, X, lines = setup(np.zeros(3))
    k = lines.weight > 0
    assert k.sum() > 500
    uv = np.stack([c.project(X)[0] for c in cams])
    offset = np.einsum("kvi,kvi->kv", lines.normal, lines.target - uv)[k]
    assert np.abs(np.median(offset)) < 0.05 and np.abs(offset).mean() < 0.3


def test_rim_rows_pull_a_shifted_model_back():
    shift = np.array([0.0, 0.0, 0.02])  # 2 cm up: about 2.7 px in every camera
    cams, V, F, X, lines = setup(shift)
    K, n = len(cams), len(X)
    # each row asks for the displacement along the contour normal that the truth asks for
    uv = np.stack([c.project(X)[0] for c in cams])
    uv_true = np.stack([c.project(V)[0] for c in cams])
    k = lines.weight > 0
    got = np.einsum("kvi,kvi->kv", lines.normal, lines.target - uv)[k]
    want = np.einsum("kvi,kvi->kv", lines.normal, uv_true - uv)[k]
    assert np.corrcoef(got, want)[0, 1] > 0.9 and abs(np.median(got - want)) < 0.3
    # with flows that missed the motion (zero), the rows still move the rim back
    vis = np.stack([MeshScene(X, F).visible(c, X, vertex_normals(X, F)) for c in cams])
    sf = solve_scene_flow(X, cams, np.zeros((K, n, 2)), vis.astype(float), min_condition=1e-3, lines=lines)
    rim = sf.valid & (lines.count > 0)
    assert rim.sum() > 100
    along = sf.displacement[rim] @ (-shift / np.linalg.norm(shift))
    assert np.median(along) > 0.0005 and (along > -0.001).mean() > 0.9


def blob_case(with_blob: bool):
    """The ball of radius 0.4 as the model; the video silhouettes are the ball's own plus, with
    ``with_blob``, a ball of radius 0.12 whose centre is 0.7 from the model's (a limb the flow
    lost: 0.18 beyond the model's surface, about 25 px in these cameras)."""
    from meshtrack.tracking.rim_constraints import coverage_constraints

    cams = list(ring_cameras(6, 400, 300, focal=400.0).values())
    V, F = ball(radius=0.4, subdivisions=4)
    Vb, Fb = ball(radius=0.12, subdivisions=3)
    centre = np.array([0.7, 0.0, 0.0])
    video = [MeshScene(V, F).render(c).mask for c in cams]
    if with_blob:
        video = [m | MeshScene(Vb + centre, Fb).render(c).mask for m, c in zip(video, cams)]
    sdf = [signed_distance(m, precise=False) for m in video]
    renders = [MeshScene(V, F).render(c) for c in cams]
    rows = coverage_constraints(V, vertex_normals(V, F), cams, renders, sdf, weight=1.0, min_px=8.0)
    return cams, V, F, centre, video, sdf, renders, rows


def test_no_coverage_rows_when_the_model_covers_the_silhouettes():
    *_, rows = blob_case(with_blob=False)
    assert (rows.weight > 0).sum() == 0


def test_coverage_rows_reach_a_lost_limb_the_rim_rows_do_not():
    cams, V, F, centre, video, sdf, renders, rows = blob_case(with_blob=True)
    k, v = np.nonzero(rows.weight > 0)
    assert len(k) > 10  # measured 22 rows in 4 of the 6 cameras
    # every row points from its rim vertex towards the blob, and its target lies on the blob's contour
    c_uv = np.stack([c.project(centre[None])[0][0] for c in cams])  # (K, 2)
    uv = np.stack([c.project(V)[0] for c in cams])  # (K, V, 2)
    towards = np.einsum("ni,ni->n", rows.normal[k, v], c_uv[k] - uv[k, v])
    assert (towards > 0).all()
    # the targets (means of the uncovered contour pixels each rim vertex is nearest to) lie on
    # the blob: inside the video silhouette, outside the model's
    t = np.floor(rows.target[k, v]).astype(int)
    video_d = np.array([sdf[kk][y, x] for kk, (x, y) in zip(k, t)])
    model_d = np.array([signed_distance(renders[kk].mask, precise=False)[y, x] for kk, (x, y) in zip(k, t)])
    assert video_d.max() <= 0.5  # measured -0.5: inside
    assert model_d.min() > 4.0  # measured 9.5 px outside at least, 30.9 px the median
    # the rim rows of the same state stop at max_px: none of them reaches the blob
    rim = rim_constraints(V, vertex_normals(V, F), cams, renders, sdf, weight=1.0, max_px=8.0)
    ask = np.einsum("kvi,kvi->kv", rim.normal, rim.target - uv)[rim.weight > 0]
    assert np.abs(ask).max() <= 8.0
    # with flows that see nothing (zero), the scene flow moves the covered-side vertices towards the blob
    K, n = len(cams), len(V)
    vis = np.stack([MeshScene(V, F).visible(c, V, vertex_normals(V, F)) for c in cams])
    sf = solve_scene_flow(V, cams, np.zeros((K, n, 2)), vis.astype(float), min_condition=1e-3, lines=rows)
    moved = sf.valid & (rows.count > 0)
    assert moved.sum() > 5  # measured 22
    along = sf.displacement[moved] @ np.array([1.0, 0.0, 0.0])
    assert np.median(along) > 0.02  # measured: the median pulled vertex moves 6.8 cm towards it


def test_rows_carried_by_an_exact_flow_agree_with_it():
    """A ball that moves 0.15 m sideways between the frames (about 20 px, beyond the rim rows'
    8 px reach), with the exact 2D flow of every vertex: measured where each camera's flow
    carries the vertex, the rim and pull rows ask for no more than the flow does, and the scene
    flow with them is the motion; measured where the vertex is, they pull the ball towards the
    contours of t+1 nearest to where it was, against the flow."""
    from meshtrack.tracking.rim_constraints import merge_constraints, outside_constraints

    cams = list(ring_cameras(6, 400, 300, focal=400.0).values())
    V, F = ball(radius=0.4, subdivisions=4)
    shift = np.array([0.15, 0.0, 0.0])
    sdf = [signed_distance(MeshScene(V + shift, F).render(c).mask, precise=False) for c in cams]
    renders = [MeshScene(V, F).render(c) for c in cams]
    normals = vertex_normals(V, F)
    o = np.stack([c.project(V + shift)[0] - c.project(V)[0] for c in cams])  # (K, V, 2)
    vis = np.stack([MeshScene(V, F).visible(c, V, normals) for c in cams]).astype(float)

    def solve(flows2d):
        rows = merge_constraints(
            rim_constraints(V, normals, cams, renders, sdf, weight=1.0, flows2d=flows2d),
            outside_constraints(V, cams, sdf, weight=1.0, flows2d=flows2d),
        )
        sf = solve_scene_flow(V, cams, np.where(vis[..., None] > 0, o, np.nan), vis, gauss_newton=2, lines=rows)
        err = np.linalg.norm(sf.displacement - shift, axis=1)[sf.valid & (rows.count > 0)]
        return rows, err

    rows, err = solve(o)
    uv = np.stack([c.project(V)[0] for c in cams])
    k = rows.weight > 0
    beyond = np.einsum("kvi,kvi->kv", rows.normal, rows.target - uv - o)[k]  # what a row asks beyond the flow
    assert k.sum() > 300  # measured 1766 rows (the flow is 16 px, median)
    # measured: median -0.06 px, 90th percentile 0.57 px
    assert abs(np.median(beyond)) < 0.3 and np.percentile(np.abs(beyond), 90) < 1.5
    assert np.percentile(err, 90) < 0.005  # measured 1.7 mm
    _, err_at_t = solve(None)
    assert np.percentile(err_at_t, 90) > 0.02  # measured 39 mm
