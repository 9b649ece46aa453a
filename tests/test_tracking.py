"""The tracking loop (meshtrack.tracking.loop) on a small textured ball seen by 4 cameras."""

import numpy as np
import pytest

from meshtrack.evaluation.metrics import overlap_error
from meshtrack.imaging.render import MeshScene
from meshtrack.tracking.loop import DatasetFrames, FlowProvider, OracleFlow, RawFlow, StepA, Tracker, TrackParams


@pytest.fixture(scope="module")
def ball6(tmp_path_factory):
    from helpers import ball_case

    return ball_case(tmp_path_factory.mktemp("track") / "ball6", frames=5)


def errors_mm(motion, gt):
    return np.linalg.norm(motion - gt, axis=2).mean(axis=1) * 1000


def test_ground_truth_mesh_has_near_zero_overlap_error(ball6):
    ds, cams, V, F, gt = ball6
    for t in range(ds.num_frames):
        scene = MeshScene(gt[t], F)
        e = overlap_error([scene.render(c).mask for c in cams], [ds.gt_silhouette(c, t) for c in ds.camera_names])
        assert e < 1e-3


def test_step_a_with_oracle_flow_follows_the_ground_truth(ball6):
    """Exact flow in place of estimated flow: what remains is the geometry chain
    (texture, rendering, scene flow, filter, deformation). The ball moves 30 mm per
    frame; its bottom cap is seen by no camera and moves only by the filter's fill."""
    ds, cams, V, F, gt = ball6
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    # the paper's loop: the silhouette rim rows (an addition) pull the rim towards a
    # contour quantised to pixels (about 5 mm here), which exact flow does not need
    p = TrackParams.paper(filter_sigma=0.05, cached_flow_first_iteration=False)
    res = Tracker(cams, F, frames, OracleFlow(gt, F, cams), p, rest_vertices=V).run(gt[0], StepA(), ds.num_frames)
    err = errors_mm(res.vertices, gt)
    assert err[-1] < 5.0, err  # 4 frames x 30 mm of motion
    assert (res.overlap_error[1:] < 0.02).all()
    assert res.vertices.shape == gt.shape and res.iterations[0] == 0 and (res.iterations[1:] >= 1).all()


def test_rawfl_leaves_unmeasured_vertices_behind(ball6):
    """RAWFL moves only what has a scene flow: the unseen bottom cap stays put."""
    ds, cams, V, F, gt = ball6
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    p = TrackParams.paper(cached_flow_first_iteration=False, max_iterations=1)
    res = Tracker(cams, F, frames, OracleFlow(gt, F, cams), p, rest_vertices=V).run(gt[0], RawFlow(), 2)
    bottom = np.argmin(V[:, 2])
    assert np.allclose(res.vertices[1, bottom], gt[0, bottom])
    seen = np.linalg.norm(res.vertices[1] - gt[1], axis=1) < 1e-3
    assert seen.mean() > 0.5


def test_step_a_with_estimated_flow_beats_rawfl(ball6):
    ds, cams, V, F, gt = ball6
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    p = TrackParams(filter_sigma=0.05, cached_flow_first_iteration=False)
    out = {}
    for name, deform in [("rawfl", RawFlow()), ("step_a", StepA())]:
        res = Tracker(cams, F, frames, FlowProvider("dis"), p, rest_vertices=V).run(gt[0], deform, ds.num_frames)
        out[name] = errors_mm(res.vertices, gt)
    # 1 px is about 17 mm here: the estimated flow drifts, but filtering keeps it well below RAWFL
    assert out["step_a"][-1] < 0.6 * out["rawfl"][-1], out


def test_baked_texture_tracks_like_exact_texturing(ball6):
    """track.texture.bake_px: Step A over 3 pairs, three iterations each and the reference pass
    (every texture drawn again), follows the exact texturing's track within a fraction of a pixel
    (1 px is about 17 mm here) and as close to the ground truth."""
    ds, cams, V, F, gt = ball6
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    out = {}
    for bake in (0.0, 1.0):
        p = TrackParams(
            filter_sigma=0.05,
            cached_flow_first_iteration=False,
            reference_variants=("step_a",),
            tr_ov=0.0,
            max_iterations=3,
            min_improvement=0.0,
            texture_bake_px=bake,
            # the ball is unlit: the light estimate only sees the tracking error's noise (its
            # coefficients reach 0.02), which would blur the comparison of the two texturings
            relight_enabled=False,
        )
        res = Tracker(cams, F, frames, FlowProvider("dis"), p, rest_vertices=V).run(gt[0], StepA(), 4)
        assert (res.iterations[1:] == 3).all()
        out[bake] = res.vertices
    diff = np.linalg.norm(out[1.0] - out[0.0], axis=2).mean(axis=1) * 1000
    # measured with DIS at its auto level (full resolution here): 0.65, 1.08, 5.74 mm at frames 1-3
    # (a third of a pixel); errors 9.11 mm exact, 7.33 mm baked at frame 3 (at medium's level 1:
    # 0.45, 1.27, 2.63 mm; 7.34 and 7.44 mm)
    assert diff[-1] < 8.5 and diff.mean() < 3.0, diff
    err_exact, err_baked = errors_mm(out[0.0], gt[:4])[-1], errors_mm(out[1.0], gt[:4])[-1]
    assert err_baked < err_exact + 0.5, (err_exact, err_baked)


def test_library_defaults_are_the_schema_defaults():
    """TrackParams() is what the track stage runs with an empty config section: every
    field the schema's track section knows has the schema's default."""
    from pathlib import Path

    import yaml

    schema = yaml.safe_load((Path(__file__).parents[1] / "config/schema.yaml").read_text())
    section = schema["properties"]["track"]["properties"]

    def defaults(props, prefix=""):
        for k, v in props.items():
            if v.get("type") == "object" and "properties" in v:
                yield from defaults(v["properties"], f"{prefix}{k}_")
            else:
                yield f"{prefix}{k}", v["default"]

    got = TrackParams()
    known = 0
    for name, default in defaults(section):
        if hasattr(got, name):
            known += 1
            want = tuple(default) if isinstance(default, list) else default
            assert getattr(got, name) == want, name
    assert known >= 20
    assert TrackParams.paper().silhouette_weight == 0 and TrackParams.paper().predict == 0


def test_faithful_config_is_the_papers_loop():
    """config/faithful.yaml over the default config gives TrackParams.paper() (the two
    spell the paper's settings out in two places: they must agree)."""
    from pathlib import Path

    import yaml
    from snakemake.utils import validate

    from meshtrack.workflow.config import deep_merge

    repo = Path(__file__).parents[1]
    cfg = deep_merge(
        yaml.safe_load((repo / "config/config.yaml").read_text()),
        yaml.safe_load((repo / "config/faithful.yaml").read_text()),
    )
    validate(cfg, str(repo / "config/schema.yaml"))
    got, want = TrackParams.from_config(cfg["track"]), TrackParams.paper()
    for name in (
        "predict",
        "background",
        "filter_tolerance_px",
        "filter_camera_tolerance",
        "filter_max_step_m",
        "filter_fill_invalid",
        "filter_accept_closer",
        "silhouette_weight",
        "silhouette_pull",
        "coarse_iterations",
    ):
        assert getattr(got, name) == getattr(want, name), name
    assert cfg["step_b"]["dense_weight"] == 0 and cfg["markers"]["max_step_a_overlap"] is None
    assert cfg["step_b"]["local_rotations"] == 0
