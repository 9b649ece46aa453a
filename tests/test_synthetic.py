"""Synthetic sequences: the template, the motions, the skirt, and the datasets' ground truth."""

from __future__ import annotations

import filecmp
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from synthetic_checks import (
    assert_dataset_passes_check,
    assert_gt_flow_explains_the_images,
    assert_gt_vertices_inside_gt_silhouettes,
    assert_scan_is_frame0,
)

from meshtrack.data.cameras import mean_up
from meshtrack.data.dataset import Dataset
from meshtrack.data.mesh import edges
from meshtrack.defaults import with_defaults
from meshtrack.errors import MeshtrackError
from meshtrack.evaluation.metrics import signed_volume
from meshtrack.imaging.render import MeshScene
from meshtrack.synthetic import DEFAULTS, Sequence, resolve, synthesize
from meshtrack.synthetic import generate as gen
from meshtrack.synthetic import motion as motion_mod
from meshtrack.synthetic.animation import animate
from meshtrack.synthetic.body import (
    LEG_SEGMENTS,
    J,
    build_template,
    leg_clearance,
    mesh_topology,
    segment_distance,
)
from meshtrack.synthetic.cloth import DEFAULTS as CLOTH_DEFAULTS
from meshtrack.synthetic.cloth import SkirtModel
from meshtrack.synthetic.solid_texture import BOTTOM, SKIRT, TOP, BodyTexture
from meshtrack.synthetic.studio import Studio
from meshtrack.workflow.config import deep_merge

REPO = Path(__file__).resolve().parents[1]


def template(clothing: str = "none"):
    """The 3000-face test subject (built once per process, as synthesize does)."""
    t = DEFAULTS["template"]
    return gen._template(
        3000, t["height"], clothing, t["arm_angle"], tuple(sorted(DEFAULTS["skirt"].items())), t["weight_blend"]
    )


def tiny_params(**over) -> dict:
    """The synthetic settings of config/tiny.yaml's sequence, with overrides."""
    cfg = yaml.safe_load((REPO / "config" / "tiny.yaml").read_text())
    p = deep_merge(cfg.get("synthetic", {}), cfg["sequences"]["tiny"]["synthetic"])
    return deep_merge(p, over)


# A second dataset exercising the options: skirt, OPENCV lens distortion, non-square
# images, no shadow, another seed.
VARIANT = {
    "seed": 5,
    "clothing": "skirt",
    "frames": 4,
    "cameras": {"count": 3, "resolution": [128, 112], "distortion": "opencv"},
    "lighting": {"shadow_strength": 0.0},
}


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth") / "tiny"
    seq = synthesize(root, tiny_params())
    return root, seq


@pytest.fixture(scope="session")
def variant(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth") / "variant"
    seq = synthesize(root, tiny_params(**VARIANT))
    return root, seq


@pytest.fixture(params=["tiny", "variant"])
def dataset(request):
    root, seq = request.getfixturevalue(request.param)
    return Dataset(root), seq


def _schema_defaults(node: dict):
    if node.get("type") == "object" and "properties" in node:
        return {k: _schema_defaults(v) for k, v in node["properties"].items()}
    return node.get("default")


# ------------------------------------------------------------------ configuration
def test_schema_documents_and_defaults_every_library_setting():
    schema = yaml.safe_load((REPO / "config" / "schema.yaml").read_text())
    section = schema["properties"]["synthetic"]
    assert section["default"] == {}
    assert "synthetic" in schema["properties"]["sequences"]["additionalProperties"]["properties"]
    assert _schema_defaults(section) == DEFAULTS

    def documented(node, path):
        # the keys of an optional mapping (default null, e.g. cameras.cutoff) are required, not defaulted
        required = set(node.get("required", []))
        for k, v in node.get("properties", {}).items():
            assert "description" in v and ("default" in v or k in required), (
                f"{path}.{k} lacks a description or default"
            )
            documented(v, f"{path}.{k}")

    documented(section, "synthetic")


def test_bad_settings_fail_clearly(tmp_path):
    with pytest.raises(MeshtrackError, match=r"synthetic\.cameras\.fov is not a setting"):
        resolve({"cameras": {"fov": 40}})
    with pytest.raises(MeshtrackError, match=r"synthetic\.motion must be one of"):
        resolve({"motion": "dance"})
    # a folder that is not ours is never overwritten
    other = tmp_path / "precious"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(MeshtrackError, match="not a synthetic dataset written by meshtrack"):
        synthesize(other, tiny_params())
    assert [p.name for p in other.iterdir()] == ["notes.txt"]


# ------------------------------------------------------------------ the template
@pytest.mark.slow
def test_template_is_one_closed_manifold_person():
    tpl = build_template(faces=3000)
    V, F = tpl.vertices, tpl.faces
    topo = mesh_topology(F, len(V))
    assert topo == {"boundary_edges": 0, "nonmanifold_edges": 0, "misoriented_edges": 0, "components": 1, "euler": 2}
    assert signed_volume(V, F) > 0.03  # outward-facing, a body's volume (m^3)
    assert abs(len(F) - 3000) <= 150
    assert V[:, 2].min() == pytest.approx(0.0, abs=0.015) and V[:, 2].max() == pytest.approx(1.68, abs=0.015)
    # head on top, hands at the end of the arms, feet on the floor, pointing forward (+y)
    rest, L = tpl.skeleton.rest, tpl.shape.landmarks
    for side in ("l", "r"):
        along = (V - rest[J[f"{side}_wrist"]]) @ L[f"{side}_arm_dir"]
        assert along.max() > 0.14, "the arm ends in a hand"
        foot = tpl.labels == J[f"{side}_ankle"]
        assert foot.sum() > 10 and V[foot, 1].max() > 0.12 and V[foot, 2].min() < 0.01
    assert (tpl.labels == J["head"]).sum() > 50
    W = tpl.weights
    assert np.allclose(W.sum(axis=1), 1.0) and W.min() >= 0 and ((W > 0).sum(axis=1) <= 4).all()
    # smooth, not a rigid segmentation: a good share of vertices blend two or more joints
    assert (W.max(axis=1) < 0.9).mean() > 0.1
    e = edges(F)
    jump = np.abs(W[e[:, 0]] - W[e[:, 1]]).max(axis=1)  # no seams: weights change gradually along edges
    assert jump.max() < 0.7 and np.percentile(jump, 90) < 0.3


@pytest.mark.slow
def test_skirt_is_part_of_the_mesh_around_the_legs():
    tpl = template("skirt")
    topo = mesh_topology(tpl.faces, len(tpl.vertices))
    assert topo["boundary_edges"] == 0 and topo["components"] == 1 and topo["euler"] == 2
    V, g = tpl.vertices, tpl.shape.skirt_geometry
    bell = (V[:, 2] > g["z_bottom"] + 0.03) & (V[:, 2] < 0.8)
    r = np.hypot(V[bell, 0], V[bell, 1])
    assert np.median(tpl.skirt[bell][r > 0.2]) > 0.9  # the bell's surface belongs to the skirt
    assert r.max() == pytest.approx(g["bottom_radii"][0], rel=0.1)
    assert tpl.skirt[V[:, 2] > 1.2].max() < 0.05  # the torso is not


# ------------------------------------------------------------------ motions
@pytest.mark.parametrize("motion,fastest", [("walk", 0.15), ("kick", 0.3), ("turn", 0.1)])
def test_motions_start_in_the_scan_pose_and_blend_in_smoothly(motion, fastest):
    tpl = template()
    local, root = motion_mod.pose(motion, np.array([0.0, 1e-3, 2.0]), tpl.shape)
    assert np.allclose(local[0], np.eye(3), atol=1e-12) and np.allclose(root[0], 0.0, atol=1e-12)
    assert np.abs(local[1] - np.eye(3)).max() < 1e-6 and np.abs(root[1]).max() < 1e-8  # C2 ramp: zero velocity
    an = animate(tpl, motion, 60, 25.0)
    assert np.abs(an.vertices[0] - tpl.vertices).max() < 1e-12
    step = np.linalg.norm(np.diff(an.vertices, axis=0), axis=2).max(axis=1)
    assert step[0] < 0.005 and step[0] < 0.2 * step[12] and step.max() < fastest  # ramps in, never jumps
    G = an.joints
    if motion == "walk":
        assert np.linalg.norm(G[-1, J["pelvis"], :2, 3] - G[0, J["pelvis"], :2, 3]) > 0.5
    elif motion == "kick":
        feet = G[:, [J["l_ankle"], J["r_ankle"]], 2, 3]
        assert feet.max() > 0.3  # a foot comes well off the floor
        assert np.linalg.norm(G[:, J["pelvis"], :2, 3] - G[0, J["pelvis"], :2, 3], axis=1).max() < 0.2
    else:
        fwd = G[:, J["pelvis"], :2, 1]
        heading = np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))
        assert abs(heading[-1] - heading[0]) > np.deg2rad(120)
        assert np.linalg.norm(G[:, J["pelvis"], :2, 3] - G[0, J["pelvis"], :2, 3], axis=1).max() < 0.05


def test_walk_crosses_the_capture_area_and_stays_in_it():
    tpl = template()
    t = np.linspace(0, 12, 300)
    local, root = motion_mod.pose("walk", t, tpl.shape)
    xy = tpl.skeleton.forward(local, root)[:, J["pelvis"], :2, 3]
    extent = xy.max(axis=0) - xy.min(axis=0)
    assert (extent > 1.0).all() and (extent < 1.6).all()


# ------------------------------------------------------------------ the skirt
@pytest.fixture(scope="module")
def skirt_walk():
    tpl = template("skirt")
    an = animate(tpl, "walk", 36, 25.0)
    return tpl, an


def test_skirt_deviates_from_any_rigid_leg_skinning(skirt_walk):
    tpl, an = skirt_walk
    bones = [J[n] for n in ("pelvis", "l_hip", "r_hip", "l_knee", "r_knee")]
    M = tpl.skeleton.skinning_matrices(an.joints)[:, bones]  # (F, B, 3, 4)
    Xr = np.concatenate([tpl.vertices, np.ones((len(tpl.vertices), 1))], axis=1)
    per_bone = np.einsum("fbij,vj->vfbi", M, Xr)  # (V, F, B, 3)

    def best_lbs_residual(idx):
        """RMS residual (m) of the best per-vertex weights over these bones (unconstrained LS)."""
        out = []
        for i in idx:
            A = per_bone[i].transpose(0, 2, 1).reshape(-1, len(bones))
            b = an.vertices[:, i].reshape(-1)
            w, *_ = np.linalg.lstsq(A, b, rcond=None)
            out.append(np.sqrt(np.mean((A @ w - b) ** 2)))
        return np.array(out)

    model = SkirtModel(tpl, with_defaults(CLOTH_DEFAULTS, None))
    hem = np.flatnonzero(model.amplitude > 0.6)
    control = np.flatnonzero((tpl.weights[:, bones].sum(axis=1) > 0.999) & (model.amplitude <= 1e-4))
    assert len(hem) > 30 and len(control) > 30
    assert np.median(best_lbs_residual(hem)) > 0.015
    assert best_lbs_residual(control[:: max(1, len(control) // 60)]).max() < 1e-4  # the fit itself works
    # amplitude grows towards the hem
    dev = np.linalg.norm(an.vertices - an.rigid, axis=2).mean(axis=0)
    V = tpl.vertices
    low = (tpl.skirt > 0.9) & (V[:, 2] < 0.68)
    high = (tpl.skirt > 0.9) & (V[:, 2] > 0.85)
    assert dev[low].mean() > 3 * dev[high].mean() and dev[low].mean() > 0.02


def test_skirt_does_not_pass_through_the_legs(skirt_walk):
    import pymeshlab

    tpl, an = skirt_walk
    prm = with_defaults(CLOTH_DEFAULTS, None)
    model = SkirtModel(tpl, prm)
    a = np.flatnonzero(model.amplitude > 0.05)
    rest = tpl.skeleton.rest
    for side in ("l", "r"):
        for up, lo, r1, r2 in LEG_SEGMENTS:
            ja, jb = J[f"{side}_{up}"], J[f"{side}_{lo}"]
            d0, u0, _ = segment_distance(tpl.vertices[a], rest[ja][None], rest[jb][None])
            need = np.minimum(r1 + u0 * (r2 - r1), d0) - 0.002
            d, _, _ = segment_distance(an.vertices[:, a], an.joints[:, ja, None, :3, 3], an.joints[:, jb, None, :3, 3])
            assert (d >= need[None]).all(), f"skirt inside the {side} {up}-{lo} segment"
    worst = 0
    for f in range(0, len(an.vertices), 5):
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(an.vertices[f], tpl.faces))
        ms.compute_selection_by_self_intersections_per_face()
        worst = max(worst, int(ms.current_mesh().face_selection_array().sum()))
    assert worst < 0.01 * len(tpl.faces)
    assert leg_clearance(tpl.shape, tpl.vertices)[0].min() < 0.01  # the underside does meet the legs


# ------------------------------------------------------------------ texture
def test_texture_richness_goes_from_uniform_patches_to_detail_finer_than_triangles():
    tpl = template()
    rng = np.random.default_rng(0)
    F = tpl.faces
    tri = rng.integers(len(F), size=400)
    b = rng.dirichlet([1, 1, 1], size=(400, 12))
    pts = np.einsum("tsk,tkd->tsd", b, tpl.vertices[F[tri]])  # 12 points in each triangle
    flat = pts.reshape(-1, 3)
    plain = BodyTexture(tpl.shape, seed=3, richness=0.0, detail=0.008)
    rich = BodyTexture(tpl.shape, seed=3, richness=1.0, detail=0.008)
    reg = plain.regions(flat)
    body = flat[:, 2] < 1.4  # below the face (eyes and mouth are painted in any case)
    for r in (TOP, BOTTOM):
        m = (reg == r) & body
        assert np.ptp(plain.albedo(flat[m]), axis=0).max() == 0.0
        assert rich.albedo(flat[m]).std(axis=0).max() > 0.05
    # texture varies inside single triangles: it is evaluated per hit, not per vertex
    colours = rich.albedo(flat).reshape(400, 12, 3)
    inside = (reg.reshape(400, 12) == TOP).all(axis=1) | (reg.reshape(400, 12) == BOTTOM).all(axis=1)
    assert inside.sum() > 50 and np.median(colours[inside].std(axis=1).max(axis=1)) > 0.02
    skirt = BodyTexture(template("skirt").shape, seed=3, richness=1.0)
    assert (skirt.regions(np.array([[0.0, 0.25, 0.65]])) == SKIRT).all()


# ------------------------------------------------------------------ datasets
def test_dataset_passes_check(dataset):
    ds, seq = dataset
    assert_dataset_passes_check(ds, seq)


def test_frame0_is_the_scan_pose_placed_in_the_world(tiny):
    root, seq = tiny
    ds = Dataset(root)
    V, F = ds.scan
    gt0 = assert_scan_is_frame0(ds)
    assert np.abs(V - gt0).max() > 0.3  # the scan is in its own frame: alignment has work to do
    e = edges(F)
    rest = seq.template.vertices
    L0 = np.linalg.norm(gt0[e[:, 0]] - gt0[e[:, 1]], axis=1)
    assert np.abs(L0 - np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)).max() < 1e-5
    assert np.array_equal(F, seq.faces)


def test_world_frame_has_no_up_axis_but_the_cameras_tell_it(tiny):
    root, seq = tiny
    ds = Dataset(root)
    meta = json.loads((root / "ground_truth" / "synthetic.json").read_text())
    up = mean_up(list(ds.cameras.values()))
    assert np.degrees(np.arccos(np.clip(up @ meta["up_world"], -1, 1))) < 2.0
    assert np.abs(up).max() < 0.95  # no coordinate axis is up
    gt0 = np.asarray(ds.gt_vertices[0], dtype=np.float64)
    height = (gt0 - np.asarray(meta["floor_point_world"])) @ np.asarray(meta["up_world"])
    assert height.min() == pytest.approx(0.0, abs=0.01) and height.max() == pytest.approx(1.68, abs=0.02)
    off = Studio(resolve(tiny_params(world={"random_transform": False})), 0)
    assert mean_up(list(off.cameras.values())) @ [0, 0, 1] > np.cos(np.deg2rad(2.0))


def test_gt_silhouettes_equal_the_rendered_coverage(dataset):
    ds, _ = dataset
    V, F = ds.scan
    for t in range(ds.num_frames):
        scene = MeshScene(np.asarray(ds.gt_vertices[t], dtype=np.float64), F)
        for name, cam in ds.cameras.items():
            sil = ds.gt_silhouette(name, t)
            assert sil.any()
            assert np.array_equal(scene.render(cam).mask, sil), f"{name} frame {t}"


def test_gt_vertices_project_inside_the_gt_silhouettes(dataset):
    ds, _ = dataset
    assert_gt_vertices_inside_gt_silhouettes(ds)


def test_gt_flow_agrees_with_the_images(dataset):
    """Warping frame t+1 back by the GT flow reproduces frame t within the noise, and better
    than the flow shifted by half a pixel either way (the pixel-centre convention is right)."""
    ds, seq = dataset
    assert_gt_flow_explains_the_images(ds, seq.p["noise"]["sigma"])


def test_plates_are_textured_and_the_shadow_is_soft_and_not_in_the_silhouette(tiny, variant):
    def darker_outside(root):
        ds = Dataset(root)
        frac = []
        for name in ds.camera_names:
            plate = ds.background(name).astype(np.float32)
            assert plate.std() > 15  # a textured studio, not a flat backdrop
            for t in range(ds.num_frames):
                d = (ds.frame(name, t).astype(np.float32) - plate).mean(axis=2)
                out = ~ds.gt_silhouette(name, t)
                frac.append((d[out] < -8).mean())
        return np.array(frac)

    assert darker_outside(tiny[0]).max() > 1e-3  # the subject's shadow darkens the floor
    assert darker_outside(variant[0]).max() < 1e-4  # shadow_strength 0: only noise
    seq = tiny[1]
    scene = MeshScene(seq.gt[3].astype(np.float64), seq.faces)
    occ = seq.studio.shadow_map(scene, seq.vertices_studio[3])[0]
    shadowed = occ > 0.05
    assert shadowed.sum() > 100 and ((occ > 0.05) & (occ < 0.95)).sum() > 0.3 * shadowed.sum()  # penumbra


@pytest.mark.slow
def test_same_seed_gives_identical_files(tiny, tmp_path):
    root, _ = tiny
    gen._template.cache_clear()  # rebuild the template too
    again = tmp_path / "again"
    synthesize(again, tiny_params())
    files = sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    assert len(files) > 50
    match, mismatch, errors = filecmp.cmpfiles(root, again, [str(f) for f in files], shallow=False)
    assert not mismatch and not errors
    other = Sequence(tiny_params(seed=9))
    assert not np.allclose(other.gt[0], np.load(root / "ground_truth" / "vertices.npy")[0], atol=0.1)
