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
