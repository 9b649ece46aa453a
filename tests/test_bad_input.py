"""The catalogue of bad input (issue 16): each case breaks a copy of the tiny ball dataset
(or the config) and asserts which stage stops it, that the message is one line naming
the file or key, and that the dataset folder is unchanged by the attempt.

Stages: "dag" is what runs when the workflow is planned (meshtrack.workflow.config:
the config against the schema, every sequence.yaml, every value naming something);
"reader" is meshtrack.data.dataset.Dataset, which every stage opens; "check" is the check
stage's meshtrack.data.dataset_check.summarize (decoding and the scan's topology). Cases that the
pipeline handles are in the catalogue too, with the warning the check stage gives.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from helpers import ball
from workflow_utils import REPO, run_snakemake, write_config

from meshtrack.data.atomic import atomic_dir, atomic_path
from meshtrack.data.dataset import Dataset
from meshtrack.data.dataset_check import summarize
from meshtrack.data.mesh import write_ply
from meshtrack.errors import DatasetError, MeshtrackError
from meshtrack.imaging.flow import METHODS
from meshtrack.workflow.config import WorkflowConfig, config_problem

SCHEMA = REPO / "config" / "schema.yaml"


def digest(root: Path) -> dict:
    return {
        str(p.relative_to(root)): hashlib.md5(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


# ------------------------------------------------------------------ ways to break a dataset
def cameras_line(root, camera_id, line):
    p = root / "calibration" / "cameras.txt"
    rows = p.read_text().splitlines()
    rows = [line if r.split()[:1] == [str(camera_id)] else r for r in rows]
    p.write_text("\n".join(rows) + "\n")


def seq_yaml(root, text=None, **changes):
    p = root / "sequence.yaml"
    if text is not None:
        p.write_text(text)
        return
    d = yaml.safe_load(p.read_text())
    d.update(changes)
    p.write_text(yaml.safe_dump(d))


def ship_masks(root):
    shutil.copytree(root / "ground_truth" / "silhouettes", root / "silhouettes")


def frames_of(root, cam):
    return sorted((root / "frames" / cam).glob("*.png"))


def grey_camera(root, cam, plate=False):
    for p in frames_of(root, cam) + ([root / "background" / f"{cam}.png"] if plate else []):
        cv2.imwrite(str(p), cv2.imread(str(p), cv2.IMREAD_GRAYSCALE))


def grey_frame(root, cam, t):
    p = frames_of(root, cam)[t]
    cv2.imwrite(str(p), cv2.imread(str(p), cv2.IMREAD_GRAYSCALE))


def sixteen_bit(root, cam, shift):
    """Frames and plate of ``cam`` as 16-bit PNGs holding value << shift (8: full 16-bit
    range; 4: 12-bit data in a 16-bit PNG)."""
    for p in frames_of(root, cam) + [root / "background" / f"{cam}.png"]:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR).astype(np.uint16)
        cv2.imwrite(str(p), (img << shift) | (img >> (8 - shift)) if shift == 8 else img << shift)


def alpha_camera(root, cam):
    for p in frames_of(root, cam):
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        cv2.imwrite(str(p), np.dstack([img, np.full(img.shape[:2], 255, np.uint8)]))


def scan(root, V, F):
    """A new scan.ply (the ground truth, of the old vertex count, goes: a capture has none)."""
    (root / "ground_truth" / "vertices.npy").unlink()
    (root / "scan.ply").unlink()
    write_ply(root / "scan.ply", V, F)


def non_manifold(root):
    V, F = ball()
    a, b = F[0, 0], F[0, 1]
    scan(root, np.vstack([V, [[0.0, 0.0, 2.0]]]), np.vstack([F, [[a, b, len(V)]]]))


def soup(root):
    V, F = ball()
    scan(root, V[F].reshape(-1, 3), np.arange(3 * len(F)).reshape(-1, 3))


def repeated_index(root):
    V, F = ball()
    scan(root, V, np.vstack([F, [[0, 0, 1]]]))


def unreferenced(root):
    V, F = ball()
    scan(root, np.vstack([V, [[0.0, 0.0, 0.0]]]), F)


def open_scan(root):
    V, F = ball()
    F = F[V[F].mean(axis=1)[:, 2] < 0.45]  # cap of the sphere cut off
    used = np.unique(F)
    scan(root, V[used], np.searchsorted(used, F))


def two_pieces(root):
    V, F = ball()
    small = V * 0.2 + [0.0, 0.0, 0.3]
    scan(root, np.vstack([V, small]), np.vstack([F, F + len(V)]))


def nan_vertex(root):
    V, F = ball()
    V[5, 1] = np.nan
    p = root / "scan.ply"
    p.unlink()
    lines = (
        [
            "ply",
            "format ascii 1.0",
            f"element vertex {len(V)}",
            "property float x",
            "property float y",
            "property float z",
            f"element face {len(F)}",
            "property list uchar int vertex_indices",
            "end_header",
        ]
        + [" ".join(map(str, v)) for v in V]
        + [f"3 {a} {b} {c}" for a, b, c in F]
    )
    p.write_text("\n".join(lines) + "\n")


def mask_size(root):
    ship_masks(root)
    cv2.imwrite(str(root / "silhouettes" / "cam01" / "000002.png"), np.zeros((100, 100), np.uint8))


def mask_jpeg(root):
    ship_masks(root)
    p = root / "silhouettes" / "cam02" / "000001.png"
    cv2.imwrite(str(p.with_suffix(".jpg")), cv2.imread(str(p)))
    p.unlink()


def mask_01(root):
    ship_masks(root)
    p = root / "silhouettes" / "cam03" / "000001.png"
    cv2.imwrite(str(p), (cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 127).astype(np.uint8))


def small_frame(root):
    cv2.imwrite(str(frames_of(root, "cam00")[2]), np.zeros((60, 80, 3), np.uint8))


def truncated_frame(root):
    p = frames_of(root, "cam01")[1]
    p.write_bytes(p.read_bytes()[:60])


def flipped_pose(root):
    from meshtrack.data.dataset import write_calibration

    cams = Dataset(root).cameras
    c = cams["cam01"]
    c.R, c.t = c.R.T, -c.R.T @ c.t
    shutil.rmtree(root / "calibration")
    write_calibration(root / "calibration", cams)


# (case, how to break the copy, stage that stops it, substrings of the one-line message)
REFUSED = [
    (
        "focal length 0",
        lambda r: cameras_line(r, 2, "2 PINHOLE 160 120 0 180 80 60"),
        "reader",
        ["calibration/cameras.txt: camera 'cam01'", "focal length (0, 180) px is not positive"],
    ),
    (
        "negative focal length",
        lambda r: cameras_line(r, 3, "3 PINHOLE 160 120 -180 -180 80 60"),
        "reader",
        ["calibration/cameras.txt: camera 'cam02'", "is not positive"],
    ),
    (
        "focal length in mm",
        lambda r: cameras_line(r, 1, "1 PINHOLE 160 120 8 8 80 60"),
        "reader",
        ["camera 'cam00'", "field of view of 169 degrees", "focal lengths are in pixels"],
    ),
    (
        "principal point normalised",
        lambda r: cameras_line(r, 1, "1 PINHOLE 160 120 180 180 0.5 -40"),
        "reader",
        ["camera 'cam00'", "principal point (0.5, -40) px lies outside the 160x120 image"],
    ),
    (
        "distortion out of range",
        lambda r: cameras_line(r, 4, "4 OPENCV 160 120 180 180 80 60 -3 0 0 0"),
        "reader",
        ["camera 'cam03'", "distortion (-3, 0, 0, 0) folds the image over"],
    ),
    (
        "COLMAP parameter count",
        lambda r: cameras_line(r, 2, "2 PINHOLE 160 120 180 80 60"),
        "reader",
        ["calibration/cameras.txt: line", "model PINHOLE takes 4 parameters (fx, fy, cx, cy), the line gives 3"],
    ),
    (
        "unknown COLMAP model",
        lambda r: cameras_line(r, 2, "2 PINHOL 160 120 180 180 80 60"),
        "reader",
        ["calibration/cameras.txt", "unknown camera model 'PINHOL' (did you mean 'PINHOLE'?)"],
    ),
    (
        "sequence.yaml not YAML",
        lambda r: seq_yaml(r, "format: 1\ncameras: [cam00\n"),
        "dag",
        ["sequence.yaml: is not valid YAML at line"],
    ),
    (
        "frames: six",
        lambda r: seq_yaml(r, frames="six"),
        "dag",
        ["sequence.yaml: frames must be a positive integer, got 'six'"],
    ),
    ("frames: 0", lambda r: seq_yaml(r, frames=0), "dag", ["sequence.yaml: frames must be a positive integer, got 0"]),
    (
        "camera name with a slash",
        lambda r: seq_yaml(r, cameras=["cam00", "cam/01"]),
        "dag",
        ["sequence.yaml: camera name 'cam/01' is not a plain folder name"],
    ),
    ("sequence.yaml format 2", lambda r: seq_yaml(r, format=2), "dag", ["sequence.yaml: unknown format version 2"]),
    (
        "mask of another size at frame 2",
        mask_size,
        "reader",
        ["silhouettes/cam01/000002.png: silhouette is 100x100 but camera cam01 is calibrated at 160x120"],
    ),
    ("mask stored as JPEG", mask_jpeg, "reader", ["silhouettes/cam02/000001.jpg: silhouette must be a PNG"]),
    ("0/1 mask", mask_01, "check", ["silhouettes/cam03/000001.png: silhouette values stay at or below 1"]),
    (
        "greyscale camera, colour plate",
        lambda r: grey_camera(r, "cam01"),
        "reader",
        ["background/cam01.png: background plate is colour but the frames of camera cam01 are greyscale"],
    ),
    (
        "one greyscale frame",
        lambda r: grey_frame(r, "cam02", 1),
        "reader",
        [
            "frames/cam02/000001.png: is stored as 8-bit greyscale PNG but 000000.png of camera cam02 as 8-bit colour PNG"
        ],
    ),
    (
        "12-bit data in 16-bit PNGs",
        lambda r: sixteen_bit(r, "cam03", 4),
        "check",
        ["frames/cam03/000000.png: 16-bit image whose values stay below 4096", "scale it"],
    ),
    ("non-manifold scan", non_manifold, "check", ["scan.ply: 1 edges are shared by more than two faces (non-manifold"]),
    ("triangle soup", soup, "check", ["scan.ply: 1280 of 1280 faces share no edge with another face"]),
    ("face using a vertex twice", repeated_index, "check", ["scan.ply: 1 of 1281 faces use a vertex twice"]),
    ("unreferenced vertex", unreferenced, "check", ["scan.ply: 1 vertices are used by no face (first: 642)"]),
    (
        "frame that cannot be opened",
        lambda r: (frames_of(r, "cam00")[1].unlink(), (r / "frames" / "cam00" / "000001.png").mkdir()),
        "reader",
        ["frames/cam00/000001.png: cannot be opened (Is a directory): check its permissions"],
    ),  # as root,
    # chmod 000 would not stop the reader; a folder under a frame's name fails the same open()
    # handled before this issue, kept in the catalogue
    (
        "missing frame",
        lambda r: frames_of(r, "cam02")[1].unlink(),
        "reader",
        ["frames/cam02/000001.png: frame is missing"],
    ),
    (
        "frame of another size",
        small_frame,
        "reader",
        ["frames/cam00/000002.png: frame is 80x60 but camera cam00 is calibrated at 160x120"],
    ),
    ("truncated frame", truncated_frame, "check", ["frames/cam01/000001.png: cannot be decoded"]),
    ("NaN scan vertex", nan_vertex, "check", ["scan.ply: 1 vertices hold NaN"]),
    ("camera pose inverted", flipped_pose, "check", ["calibration: camera(s) cam01 do not see the scene centre"]),
    (
        "missing plate",
        lambda r: (r / "background" / "cam02.png").unlink(),
        "reader",
        ["background/cam02.png: background plate is missing"],
    ),
]

HANDLED = [
    ("16-bit frames, full range", lambda r: sixteen_bit(r, "cam03", 8), "camera(s) cam03 have 16-bit frames"),
    ("alpha channel", lambda r: alpha_camera(r, "cam00"), "camera(s) cam00 have an alpha channel"),
    (
        "greyscale camera and plate",
        lambda r: grey_camera(r, "cam02", plate=True),
        "camera(s) cam02 have greyscale frames, the others colour",
    ),
    ("open scan", open_scan, "scan.ply: the mesh is open"),
    ("scan in two pieces", two_pieces, "scan.ply: 2 separate pieces"),
]


def broken_copy(ball_dataset, tmp_path, breaker) -> Path:
    root = tmp_path / "ds"
    shutil.copytree(ball_dataset, root)
    breaker(root)
    return root


def stop_stage(root: Path) -> str | None:
    """Run the doors in pipeline order; the name of the one that refuses (re-raising its error)."""
    from snakemake.utils import validate

    cfg = {"sequences": {"ds": {"path": str(root)}}}
    validate(cfg, str(SCHEMA))  # the defaults, as the Snakefile fills them in
    for name, door in [
        ("dag", lambda: WorkflowConfig(cfg, SCHEMA).check_names(METHODS)),
        ("reader", lambda: Dataset(root)),
        ("check", lambda: summarize(Dataset(root))),
    ]:
        try:
            door()
        except MeshtrackError as exc:
            exc.stage = name
            raise
    return None


@pytest.mark.parametrize("case, breaker, stage, parts", REFUSED, ids=[c[0] for c in REFUSED])
def test_refused_at_the_door(ball_dataset, tmp_path, case, breaker, stage, parts):
    root = broken_copy(ball_dataset, tmp_path, breaker)
    before = digest(root)
    with pytest.raises(DatasetError) as err:
        stop_stage(root)
    msg = str(err.value)
    assert err.value.stage == stage, msg
    assert "\n" not in msg and len(msg) < 600, msg
    for part in parts:
        assert part in msg, msg
    assert str(root) in msg  # the file named in full
    assert digest(root) == before  # the attempt changed nothing in the dataset


@pytest.mark.parametrize("case, breaker, warning", HANDLED, ids=[c[0] for c in HANDLED])
def test_handled_with_a_warning(ball_dataset, tmp_path, case, breaker, warning):
    root = broken_copy(ball_dataset, tmp_path, breaker)
    before = digest(root)
    summary = summarize(Dataset(root))
    assert any(warning in w for w in summary["warnings"]), summary["warnings"]
    assert all("\n" not in w for w in summary["warnings"])
    assert digest(root) == before


def test_16bit_frames_read_as_their_top_8_bits(ball_dataset, tmp_path):
    ref = Dataset(ball_dataset).frame("cam03", 1)
    root = broken_copy(ball_dataset, tmp_path, lambda r: sixteen_bit(r, "cam03", 8))
    np.testing.assert_array_equal(Dataset(root).frame("cam03", 1), ref)  # v * 257 >> 8 == v


def test_clean_dataset_has_no_warnings(ball_dataset):
    assert summarize(Dataset(ball_dataset))["warnings"] == []


# ------------------------------------------------------------------ config values
CONFIG = [
    ({"chek": {}}, "config: chek: unknown key (did you mean 'check'?)"),
    ({"track": {"silhuette": {}}}, "config: track.silhuette: unknown key (did you mean 'silhouette'?)"),
    (
        {"report": {"variant": "stepb"}},
        "config: report.variant: 'stepb' is not a valid choice (did you mean 'step_b'?)",
    ),
    ({"report": {"methods": ["foo"]}}, "config: report.methods: 'foo' is not a flow method"),
    ({"refine": {"method": "foo"}}, "config: refine.method: 'foo' is not a flow method"),
    ({"table1": {"reference": "foo"}}, "config: table1.reference: 'foo' is not a flow method"),
    ({"table1": {"methods": ["dis", "bro"]}}, "config: table1.methods: 'bro' is not a flow method"),
    ({"report": {"frames": [0, 3]}}, "config: report.frames: frame(s) [3] outside sequence 'ds''s 3 frames"),
    (
        {"report": {"cameras": ["cam9"]}},
        "config: report.cameras: 'cam9' is not a camera of sequence 'ds' (did you mean 'cam03'?)",
    ),
    ({"report": {"video_cameras": ["cam1"]}}, "config: report.video_cameras: 'cam1' is not a camera"),
    ({"evaluate": {"motions": {"mine": "x.npz"}}}, "config: evaluate.motions: 'mine' does not match"),
    (
        {"sequences": {"ds": {"report": {"methods": ["dsi"]}}}},
        "config: sequences.ds.report.methods: 'dsi' is not a flow method (or a method of evaluate.motions) "
        "(did you mean 'dis'?)",
    ),
]


@pytest.mark.parametrize("extra, message", CONFIG, ids=[m.split(":")[1].strip() for _, m in CONFIG])
def test_config_names_checked_before_anything_runs(ball_dataset, extra, message):
    cfg = {"sequences": {"ds": {"path": str(ball_dataset)}}}
    for k, v in extra.items():
        if k == "sequences":
            cfg["sequences"]["ds"].update(v["ds"])
        else:
            cfg[k] = v
    before = digest(ball_dataset)
    problem = config_problem(cfg, SCHEMA)
    if problem is None:  # a value naming something: needs the defaults the schema fills in
        from snakemake.utils import validate

        validate(cfg, str(SCHEMA))
        with pytest.raises(MeshtrackError) as err:
            wf = WorkflowConfig(cfg, SCHEMA)
            wf.validate_overrides()
            wf.check_names(METHODS)
        problem = str(err.value)
    assert message in problem and "\n" not in problem, problem
    assert any(w in problem for w in ("choices", "valid keys", "does not match", "outside"))
    assert digest(ball_dataset) == before


def test_a_motion_of_evaluate_motions_is_a_valid_report_method(ball_dataset):
    from snakemake.utils import validate

    cfg = {
        "sequences": {"ds": {"path": str(ball_dataset)}},
        "report": {"methods": ["mine"]},
        "evaluate": {"motions": {"mine/step_b": "x.npz"}},
    }
    validate(cfg, str(SCHEMA))
    WorkflowConfig(cfg, SCHEMA).check_names(METHODS)  # no error


# ------------------------------------------------------------------ one snakemake case per mechanism
@pytest.mark.slow
def test_snakemake_stops_a_bad_sequence_yaml_while_planning(ball_dataset, tmp_path):
    root = broken_copy(ball_dataset, tmp_path, lambda r: seq_yaml(r, frames="six"))
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"bad": {"path": str(root)}}})
    proc = run_snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert last == f"meshtrack: {root}/sequence.yaml: frames must be a positive integer, got 'six'", proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "results").exists()


@pytest.mark.slow
def test_snakemake_stops_a_config_naming_nothing_while_planning(ball_dataset, tmp_path):
    cfg = write_config(
        tmp_path / "cfg.yaml", {"sequences": {"ds": {"path": str(ball_dataset)}}, "report": {"methods": ["foo"]}}
    )
    proc = run_snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines()[-1].startswith("meshtrack: config: report.methods: 'foo' is not")
    assert len(proc.stderr.strip().splitlines()) <= 2  # the profile's notice and the message (measured: 2)


@pytest.mark.slow
def test_snakemake_unknown_key_is_one_line(ball_dataset, tmp_path):
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"ds": {"path": str(ball_dataset)}}, "chek": {}})
    proc = run_snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("meshtrack: config: chek: unknown key (did you mean 'check'?)")
    assert len(lines) <= 2, proc.stderr  # was 480 lines of schema


# ------------------------------------------------------------------ interrupted writers
def test_stale_temporaries_of_a_killed_writer_are_removed(tmp_path):
    datasets = tmp_path / "datasets"
    report_dir = tmp_path / "results" / "walk" / "dis"
    (datasets / ".walk.k1ll3d_x.tmp" / "frames").mkdir(parents=True)  # a killed synthesize
    (datasets / ".walk2.abcdefgh.tmp").mkdir()  # another sequence's
    (report_dir / ".report.zz9_plur.tmp").mkdir(parents=True)  # a killed report
    (report_dir / ".metrics.q1w2e3r4.tmp.json").write_text("{")  # a killed write_json
    with atomic_dir(datasets / "walk") as tmp:
        (tmp / "sequence.yaml").write_text("format: 1\n")
    with atomic_dir(report_dir / "report") as tmp:
        (tmp / "index.html").write_text("<html/>")
    with atomic_path(report_dir / "metrics.json") as tmp:
        tmp.write_text("{}")
    assert sorted(p.name for p in datasets.iterdir()) == [".walk2.abcdefgh.tmp", "walk"]
    assert sorted(p.name for p in report_dir.iterdir()) == ["metrics.json", "report"]
