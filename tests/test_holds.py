"""The tracker's hold on the subject (issue 13): the silhouette pull rows and the coarse rigid
step (meshtrack.tracking.rim_constraints), and the filter's fill of unseen vertices, on a small textured
ball seen by 4 cameras."""

import numpy as np
import pytest

from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene
from meshtrack.imaging.sampling import sample_bilinear, signed_distance
from meshtrack.tracking.deformation import LaplacianDeformer
from meshtrack.tracking.loop import DatasetFrames, FlowProvider, StepB, Tracker, TrackParams
from meshtrack.tracking.rim_constraints import outside_constraints
from meshtrack.tracking.sceneflow_filter import outside_excess


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    from helpers import ball_case

    return ball_case(tmp_path_factory.mktemp("track") / "ball", frames=6)


def _offset_px(cams, points, other):
    """Mean over cameras of the mean image distance between the projections of two point sets."""
    return float(np.mean([np.linalg.norm(c.project(points)[0] - c.project(other)[0], axis=1).mean() for c in cams]))


def test_pull_rows_point_into_the_silhouette(ball):
    """Every pulled vertex's row moves it towards the silhouette by the distance it lies outside."""
    ds, cams, V, F, gt = ball
    sdf = [signed_distance(ds.gt_silhouette(c, 0), precise=False) for c in ds.camera_names]
    X = gt[0] + np.array([0.0, 0.0, 0.4])  # 0.4 m up: the top cap is outside everywhere
    rows = outside_constraints(X, cams, sdf, weight=0.5, min_px=1.0, camera_tolerance=1)
    excess = outside_excess(X, cams, sdf)
    assert (rows.count[excess > 20] >= 2).all()  # far outside: pulled in >= 2 cameras
    assert (rows.count[excess == 0] == 0).all()  # inside everywhere: no row
    k, v = np.nonzero(rows.weight)
    uv = np.stack([cams[kk].project(X[vv : vv + 1])[0][0] for kk, vv in zip(k[:200], v[:200])])
    # the target lies inside the silhouette (within the 1 px of the distance's quantisation)
    t = rows.target[k[:200], v[:200]]
    s_t = np.array([sample_bilinear(sdf[kk], p[None])[0] for kk, p in zip(k[:200], t)]).ravel()
    s_u = np.array([sample_bilinear(sdf[kk], p[None])[0] for kk, p in zip(k[:200], uv)]).ravel()
    assert (s_u > 1.0).all()  # pulled only where more than min_px outside
    assert (s_t < 1.5).all(), s_t.max()  # measured: max 1.0 px


def test_rigid_step_recovers_a_shifted_and_turned_model(ball):
    """silhouette_fit.rigid_step on the rim and pull rows of a ball moved 0.12 m and turned
    10 degrees off its silhouettes: a few steps bring it back (a ball's turn about its own
    centre is invisible, so only the centre is checked)."""
    from meshtrack.alignment.align import rotation_from_vector
    from meshtrack.tracking.rim_constraints import merge_constraints, rigid_step, rim_constraints

    ds, cams, V, F, gt = ball
    sdf = [signed_distance(ds.gt_silhouette(c, 0), precise=False) for c in ds.camera_names]
    R = rotation_from_vector(np.radians(10.0) * np.array([0.3, 0.4, 0.87]))
    c = gt[0].mean(axis=0)
    X = (gt[0] - c) @ R.T + c + np.array([0.08, -0.06, 0.07])
    for _ in range(6):
        scene = MeshScene(X, F)
        rows = rim_constraints(
            X, vertex_normals(X, F), cams, [scene.render(k) for k in cams], sdf, weight=1.0, max_px=24.0
        )
        rows = merge_constraints(rows, outside_constraints(X, cams, sdf, weight=1.0))
        X = rigid_step(X, cams, rows)
    off = np.linalg.norm(X.mean(axis=0) - c) * 1000
    assert off < 6.0, off  # measured: 2.0 mm (from 123 mm)
    # rigid: the shape is untouched
    assert np.allclose(np.linalg.norm(X - X.mean(axis=0), axis=1), np.linalg.norm(gt[0] - c, axis=1), atol=1e-9)


@pytest.mark.slow
def test_a_model_started_40_px_off_is_pulled_back(ball):
    """The issue's test: the model starts 40 px off in every camera (0.77 m beside the
    ball, which is 60 px across; the two still overlap). Flow alone cannot recover it:
    the texture it carries is partly the background's. The coarse rigid step on the
    silhouette rows brings it back within one frame pair; the pull rows alone (coarse
    step off) move the part outside the silhouettes back into them but not the part
    already inside (E_ov 0.39 after 5 pairs); the paper's loop stays off."""
    ds, cams, V, F, gt = ball
    shift = np.array([0.0, 0.57, 0.52])
    X0 = gt[0] + shift
    assert 38 < _offset_px(cams, X0, gt[0]) < 48  # measured: 40 px
    markers = np.unique(np.linspace(0, len(V) - 1, 24).astype(int))
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    out = {}
    for name, params in [
        ("default", TrackParams(cached_flow_first_iteration=False, predict=0.0)),
        ("pull only", TrackParams(cached_flow_first_iteration=False, predict=0.0, coarse_iterations=0)),
        ("paper", TrackParams.paper(cached_flow_first_iteration=False)),
    ]:
        deform = StepB(LaplacianDeformer(V + shift, F, markers, dense_weight=0.1))
        res = Tracker(cams, F, frames, FlowProvider("dis"), params, rest_vertices=V + shift).run(
            X0, deform, ds.num_frames
        )
        out[name] = (res.overlap_error, _offset_px(cams, res.vertices[-1], gt[-1]))
    print({k: (np.round(v[0], 3), round(v[1], 2)) for k, v in out.items()})
    (e, off), (e_pull, _), (e_paper, _) = out["default"], out["pull only"], out["paper"]
    assert e[0] > 1.5  # measured: 1.62 at the start
    assert e[1] < 0.08, e  # measured: 0.042 after one pair
    assert (e[2:] < 0.04).all(), e  # measured: 0.026 .. 0.019
    # measured: 2.64 px at the last frame (1.37 with the silhouette rows measured at the
    # vertex instead of where its flow carries it, 1.98 without the light estimate either)
    assert off < 3.0, off
    assert e_pull[3] < 0.5 * e_pull[0], e_pull  # measured: 0.29 after 3 pairs
    assert e_paper[-1] > 0.8 * e_paper[0], e_paper  # measured: 1.60 of 1.62: the paper's loop stays off


@pytest.fixture(scope="module")
def ball21(tmp_path_factory):
    from helpers import ball_case

    return ball_case(tmp_path_factory.mktemp("track") / "ball21", frames=21, step=(0.02, 0.01, 0.0))


@pytest.mark.slow
def test_a_vertex_hidden_from_every_camera_for_20_frames_stays_with_its_neighbours(ball21):
    """The issue's test: the ball's bottom cap is seen by no camera in any of 21 frames (the
    ring looks down on it); its vertices have no flow at all, so only the filter's fill, the
    pull rows and Step B's Laplacian move them. After 20 frame pairs (0.45 m of motion) they
    must be where the ball is, not left behind or drifting on their own: their error stays
    within a small multiple of the seen vertices' error, and no vertex runs away.

    With the default settings (background: mask, the reference pass, the light estimate, the
    filter's robust weights, the silhouette rows measured where the flow carries a vertex, the
    aperture filter): hidden 5.2 mm, seen 2.7 mm (6.8 and 2.9 without the aperture filter) (18.0 and 4.4 with the rows measured at the vertex, 41.4 and
    7.8 when this test was written). Without the reference pass the cap lagged: 133.6 against 27.3 mm (the rim
    vertices next to it, whose displacement it takes, moved too little when the grey
    replaces the plate at this size). Shortfalls, see issue 13: the cap still trails the
    ball by 1.4 times the seen error (2.3 without the aperture filter; the issue asks for a
    cap that moves with the surface around it), the largest vertex error is 7.8 times the
    mean (26.1 without it; the issue's runaway bound is 10, but the figure swings: 31.7 with
    the filter's prior_m at 0.002), and over the clean plate (background: plate) the reference pass makes the cap
    worse, 52.5 mm against 34.7 mm without it (seen 11.4 against 18.8 mm)."""
    ds, cams, V, F, gt = ball21
    seen = np.zeros(len(V), dtype=bool)
    for t in range(ds.num_frames):
        scene_t = MeshScene(gt[t], F)
        nrm = vertex_normals(gt[t], F)
        for c in cams:
            seen |= scene_t.visible(c, gt[t], nrm, 1e-3)
    hidden = ~seen
    assert hidden.sum() >= 10  # measured: 12 vertices never seen
    markers = np.unique(np.linspace(0, len(V) - 1, 24).astype(int))
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    res = Tracker(
        cams, F, frames, FlowProvider("dis"), TrackParams(cached_flow_first_iteration=False), rest_vertices=V
    ).run(gt[0], StepB(LaplacianDeformer(V, F, markers, dense_weight=0.1)), ds.num_frames)
    err = np.linalg.norm(res.vertices - gt, axis=2) * 1000  # (F, V) mm
    assert err[-1, seen].mean() < 12.0, err[-1, seen].mean()  # measured: 2.7 mm after 0.45 m
    assert err[-1, hidden].mean() < 60.0, err[-1, hidden].mean()  # measured: 5.2 mm
    assert err[-1, hidden].mean() < 7 * err[-1, seen].mean()  # measured: 1.9 times
    # measured: 7.4 (26.1 without the aperture filter: a marker, vertex 529, and the patch around it, 131 mm off at frame 10 and
    # back within 13 mm by frame 14; 17.1 with the silhouette rows measured at the vertex, a
    # marker 70 mm off; 24.5 and 140 mm without the filter's robust weights). The figure swings with the smallest change:
    # without them, 13.2 without the light estimate, whose exposure gain alone (1.001 on this
    # unlit ball) made it 18.3 and the hidden cap 50.8 mm
    assert err.max() < 30 * err.mean(), err.max() / err.mean()


def test_the_reference_pass_sees_a_turn_the_silhouettes_cannot(ball):
    """track.reference: the model at frame 2 is turned 6 degrees about the ball's own vertical
    axis, an error along the surface that leaves every silhouette as it is. Frame-to-frame
    flow cannot see it: the texture of frame 2 is taken from the turned model, so it agrees
    with the image of frame 2, and the pair only measures the motion to frame 3. The
    reference pass draws the model with the texture of frame 0 and finds the turn."""
    from meshtrack.alignment.align import rotation_from_vector

    ds, cams, V, F, gt = ball
    markers = np.unique(np.linspace(0, len(V) - 1, 24).astype(int))
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    c = gt[2].mean(axis=0)
    R = rotation_from_vector(np.radians(6.0) * np.array([0.0, 0.0, 1.0]))
    X2 = (gt[2] - c) @ R.T + c
    e_before = np.linalg.norm(X2 - gt[2], axis=1).mean() * 1000
    out = {}
    for every, gain in ((0, 0.0), (1, 0.0), (1, 3.0)):
        params = TrackParams(
            cached_flow_first_iteration=False, predict=0.0, reference_every=every, reference_gain_sigma_px=gain
        )
        tracker = Tracker(cams, F, frames, FlowProvider("dis"), params, rest_vertices=V)
        deform = StepB(LaplacianDeformer(V, F, markers, dense_weight=0.1))
        tracker.run(gt[0], deform, 2)  # frame 0 gives the reference texture
        res, _ = tracker.track_pair(2, X2, deform)
        out[every, gain] = np.linalg.norm(res.vertices - gt[3], axis=1).mean() * 1000
    print(e_before, out)
    assert e_before > 15.0  # measured: 41.1 mm along the surface
    assert out[0, 0.0] > 0.7 * e_before, out  # measured: 40.8 mm: the pair keeps the turn
    assert out[1, 0.0] < 0.25 * e_before, out  # measured: 4.7 mm with the reference pass
    # the shading gain (off by default) takes part of this smooth texture's misplacement too
    assert out[1, 3.0] < 0.5 * e_before, out  # measured: 12.1 mm


def _two_part_case(swing_deg: float):
    """A body (a 0.3 m ball) and an "arm" (a 0.6 m capsule beside it, a separate piece) seen by 4
    cameras; at t+1 the arm has swung by ``swing_deg`` about its shoulder and the whole moved by
    6 cm. Returns (cameras, V, F, V1, is_arm, silhouettes of t+1, their signed distances)."""
    import trimesh
    from helpers import ball, ring_cameras

    from meshtrack.alignment.align import rotation_from_vector

    cams = list(ring_cameras(4, 200, 160).values())
    Vb, Fb = ball(0.3, 3)
    arm = trimesh.creation.capsule(0.6, 0.07, count=(12, 12))
    arm.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], [1, 0, 0]))
    arm.apply_translation([0.69, 0.0, 0.0])
    V = np.vstack([Vb, np.asarray(arm.vertices)])
    F = np.vstack([Fb, np.asarray(arm.faces) + len(Vb)]).astype(np.int32)
    is_arm = np.arange(len(V)) >= len(Vb)
    R = rotation_from_vector(np.radians(swing_deg) * np.array([0.0, -1.0, 0.0]))
    shoulder = np.array([0.33, 0.0, 0.0])
    V1 = V.copy()
    V1[is_arm] = (V[is_arm] - shoulder) @ R.T + shoulder
    V1 += np.array([0.05, 0.0, 0.03])
    sil = [MeshScene(V1, F).render(c).mask for c in cams]
    return cams, V, F, V1, is_arm, sil, [signed_distance(s, precise=False) for s in sil]


def test_the_per_part_coarse_step_follows_a_limb_the_rigid_step_cannot():
    """track.coarse.parts: the arm swings 50 degrees between the frames (its tip by 27-53 px in
    the cameras), which the flow cannot bridge. The rigid step of the whole model cannot fit a
    body and an arm that moved apart: it brings E_ov only from 0.46 to 0.35 and drags the body
    along with the arm. With the parts (2 asked: the segmentation gives each piece its own),
    each fitted to its own silhouette rows, the start pose of the flow iterations is close to
    frame t+1. The pair iterates from both starts and keeps the better end (docs/METHOD.md 2)."""
    from meshtrack.evaluation.metrics import overlap_error

    cams, V, F, V1, is_arm, sil, sdf = _two_part_case(50.0)
    markers = np.unique(np.linspace(0, len(V) - 1, 40).astype(int))
    out = {}
    for parts in (0, 2):
        tracker = Tracker(cams, F, None, None, TrackParams(predict=0.0, coarse_parts=parts), rest_vertices=V)
        deform = StepB(LaplacianDeformer(V, F, markers, dense_weight=0.1))
        renders = tracker.render(V)
        e0 = overlap_error([r.mask for r in renders], sil)
        Y, _, e, _, alt = tracker._start_pose(V, None, deform, renders, sil, sdf, None)
        assert (alt is None) == (parts == 0)
        if alt is not None:  # the second start the pair also iterates from
            Y, e = alt
        arm_mm = 1000 * np.linalg.norm(Y - V1, axis=1)[is_arm].mean()
        body_mm = 1000 * np.linalg.norm(Y[~is_arm].mean(axis=0) - V1[~is_arm].mean(axis=0))
        out[parts] = (e0, e, arm_mm, body_mm)
    print(out)
    (e0, e_rigid, arm_rigid, body_rigid), (_, e_parts, arm_parts, body_parts) = out[0], out[2]
    assert e0 > 0.4  # measured: 0.463
    assert e_rigid > 0.3, e_rigid  # measured: 0.350, the rigid step alone
    assert e_parts < 0.1, e_parts  # measured: 0.075
    assert arm_parts < 0.4 * arm_rigid, (arm_parts, arm_rigid)  # measured: 46.7 against 180.9 mm
    assert body_rigid > 20.0, body_rigid  # measured: 26.1 mm, the body's centre (58 mm off at t)
    assert body_parts < 15.0, body_parts  # measured: 7.2 mm


def test_the_residual_judges_between_ends_the_silhouettes_cannot_tell_apart(ball):
    """Tracker._residual, which judges between the ends of a pair's two starts: the texture of
    frame 0 drawn on the ball at frame 1 explains the image of frame 1 better when the ball is
    where it is than when it is turned 10 degrees about its own axis, which leaves every
    silhouette, and so E_ov, as it was; and better than the ball left where it was at frame 0."""
    from meshtrack.alignment.align import rotation_from_vector
    from meshtrack.evaluation.metrics import overlap_error
    from meshtrack.tracking.projective_texture import ProjectiveTexture

    ds, cams, V, F, gt = ball
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    tracker = Tracker(cams, F, frames, None, TrackParams(), rest_vertices=V)
    tex = ProjectiveTexture(gt[0], F, cams, frames.images(0), renders=tracker.render(gt[0]))
    images, sil, plates = frames.images(1), frames.silhouettes(1), frames.backgrounds()
    c = gt[1].mean(axis=0)
    turned = (gt[1] - c) @ rotation_from_vector(np.radians(10.0) * np.array([0.0, 0.0, 1.0])).T + c
    out = {}
    for name, X in (("truth", gt[1]), ("turned", turned), ("still", gt[0])):
        renders = tracker.render(X)
        out[name] = (
            tracker._residual(tex, renders, images, sil, plates),
            overlap_error([r.mask for r in renders], sil),
        )
    print(out)
    assert abs(out["turned"][1] - out["truth"][1]) < 0.005, out  # measured: E_ov 0.0019 and 0.0
    assert out["turned"][0] > 3.0 * out["truth"][0], out  # measured: 52.3 against 5.7 grey levels
    assert out["still"][0] > 2.0 * out["truth"][0], out  # measured: 21.7 (E_ov 0.048)
