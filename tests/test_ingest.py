"""Captures in (meshtrack.data.ingest): a tiny synthetic ball sequence written out as one mp4 per
camera and as image folders with odd names, its calibration as an Anipose TOML (mm) or an
EasyMocap intri/extri.yml without image sizes, ingested and compared with the original."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
import yaml
from capture_utils import write_anipose, write_easymocap_no_size, write_video, write_video_av
from helpers import make_ball_dataset

from meshtrack.data import ingest as ig
from meshtrack.data.dataset import Dataset
from meshtrack.errors import MeshtrackError

FRAMES = 16
TOL_PX = 0.01  # the bound on calibration projection differences


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """The ball moving 1.4 m over 16 frames (it uncovers most of what it covers), 4 cameras,
    160x120; videos/<cam>.mp4, images/<cam>/IMG_<t+1>.png (unpadded: only natural order is
    right), calibration.toml (mm) and easymocap/ (no image sizes)."""
    root = tmp_path_factory.mktemp("capture")
    make_ball_dataset(root / "truth", n_cams=4, frames=FRAMES, step=(0.07, 0.05, 0.0))
    ds = Dataset(root / "truth")
    frames = {c: [ds.frame(c, t) for t in range(FRAMES)] for c in ds.camera_names}
    (root / "videos").mkdir()
    for c, fr in frames.items():
        write_video(root / "videos" / f"{c}.mp4", fr)
        d = root / "images" / c
        d.mkdir(parents=True)
        for t, f in enumerate(fr):
            cv2.imwrite(str(d / f"IMG_{t + 1}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    write_anipose(root / "calibration.toml", ds.cameras)
    write_easymocap_no_size(root / "easymocap", ds.cameras)
    return root, ds, frames


def params(root, **over):
    p = {
        "videos": str(root / "videos"),
        "calibration": {"file": str(root / "calibration.toml"), "units": "mm"},
        "scan": str(root / "truth" / "scan.ply"),
    }
    p.update(over)
    return p


def projection_error(a, b, scale=(1.0, 1.0)):
    X = np.random.default_rng(0).uniform(-0.6, 0.6, (400, 3))
    return float(np.abs(a.project(X)[0] - b.project(X)[0] * np.asarray(scale)).max())


# ------------------------------------------------------------------ configuration
def test_schema_documents_every_default():
    from conftest import REPO
    from test_synthetic import _schema_defaults

    schema = yaml.safe_load((REPO / "config" / "schema.yaml").read_text())
    assert _schema_defaults(schema["properties"]["capture"]) == ig.DEFAULTS
    assert "capture" in schema["properties"]["sequences"]["additionalProperties"]["properties"]


# ------------------------------------------------------------------ videos
def test_videos_in(capture, tmp_path):
    root, ds, frames = capture
    r = ig.ingest(tmp_path / "ds", params(root))
    out = Dataset(tmp_path / "ds")
    assert out.camera_names == ds.camera_names and out.num_frames == FRAMES and out.info.fps == 25.0
    for c in ds.camera_names:
        pr = r["per_camera"][c]["probe"]
        assert pr["frames"] == FRAMES and pr["rotation"] == 0 and not pr["vfr"] and pr["fps"] == 25.0
        a = np.stack(frames[c]).astype(float)
        b = np.stack([out.frame(c, t) for t in range(FRAMES)]).astype(float)
        assert b.shape == a.shape  # 16 frames of 160x120
        psnr = 10 * np.log10(255**2 / ((a - b) ** 2).mean())
        assert psnr > 23.0  # mp4v at OpenCV's default bitrate on this noisy texture: measured 25.3-25.8 dB
        assert np.abs(a - b).mean() < 11.0  # measured 8.6-9.1 (0-255)
        assert projection_error(out.cameras[c], ds.cameras[c]) <= TOL_PX  # measured ~1e-13 px
    report = json.loads((tmp_path / "ds" / "ingest" / "report.json").read_text())
    assert report["frames"] == FRAMES and "unreliable plate" in (tmp_path / "ds/ingest/report.md").read_text()


# ------------------------------------------------------------------ rotation metadata, variable frame rate
# PyAV writes these (capture_utils.write_video_av); OpenCV's writer cannot.
@pytest.mark.parametrize("ext, rotation", [("mp4", 90), ("mkv", 270)])
def test_rotation_metadata_is_applied(capture, tmp_path, ext, rotation):
    """Frames stored turned (120x160) with a display matrix come out upright (160x120), as the
    calibration saw them, with a warning naming the file."""
    root, ds, frames = capture
    vids = tmp_path / "videos"
    vids.mkdir()
    for c, fr in frames.items():
        write_video_av(vids / f"{c}.{ext}", fr, rotation=rotation)
    stored = cv2.VideoCapture(str(vids / f"cam00.{ext}"), cv2.CAP_FFMPEG)
    stored.set(cv2.CAP_PROP_ORIENTATION_AUTO, 0)
    ok, raw = stored.read()
    assert ok and raw.shape[:2] == (160, 120)  # stored turned: 120 wide, 160 high
    assert stored.get(cv2.CAP_PROP_ORIENTATION_META) == rotation  # OpenCV's FFmpeg reads the display matrix
    stored.release()
    r = ig.ingest(tmp_path / "ds", params(root, videos=str(vids)))
    out = Dataset(tmp_path / "ds")
    for c in ds.camera_names:
        assert r["per_camera"][c]["probe"]["rotation"] == rotation
        a = np.stack(frames[c]).astype(int)
        b = np.stack([out.frame(c, t) for t in range(FRAMES)]).astype(int)
        assert b.shape == a.shape  # upright, 160x120
        assert np.abs(a - b).max() == 0  # lossless (FFV1, x264 RGB qp 0): measured 0 (0-255)
        assert any(
            f"{c}.{ext} carries rotation metadata of {rotation} degrees; its frames were rotated" in w
            for w in r["warnings"]
        ), r["warnings"]


def test_rotated_video_against_a_calibration_of_the_stored_frames(capture, tmp_path):
    """A calibration made from the frames as stored (a tool that ignored the rotation) fails, and
    the hint says the sizes are the same turned by 90 degrees."""
    root, ds, frames = capture
    vids = tmp_path / "videos"
    vids.mkdir()
    for c, fr in frames.items():
        write_video_av(vids / f"{c}.mkv", fr, rotation=90)
    calib = write_anipose(tmp_path / "calibration.toml", ds.cameras, sizes={"cam00": (120, 160)})
    _fails(
        tmp_path,
        params(root, videos=str(vids), calibration={"file": str(calib), "units": "mm"}),
        r"videos/cam00\.mkv: camera cam00: the frames are 160x120 but the calibration .*calibration\.toml says "
        r"120x160 .*; the frames are the calibration's size turned by 90 degrees \(the video's rotation "
        r"metadata says 90 degrees, applied when reading\)",
    )


STEP_MS = 40.0  # 25 fps
VFR = {  # each frame's timestamp, ms
    "a dropped frame": np.r_[np.arange(8), np.arange(9, 17)] * STEP_MS,  # one 80 ms interval
    "jitter": np.arange(FRAMES) * STEP_MS + np.tile([0.0, 12.0], FRAMES // 2),  # 52/28 ms: 30 % off
}
CFR = {
    "constant": np.arange(FRAMES) * STEP_MS,
    "jitter within VFR_TOL": np.arange(FRAMES) * STEP_MS + np.tile([0.0, 4.0], FRAMES // 2),  # 10 % off
}


@pytest.mark.parametrize("ext", ["mp4", "mkv"])
@pytest.mark.parametrize("case", [*VFR, *CFR])
def test_variable_frame_rate_is_flagged(capture, tmp_path, ext, case):
    """Frame intervals further than VFR_TOL from 1/fps: a warning naming each camera's file and the
    intervals (ingest goes on: frames are taken in decoding order); a constant rate, or jitter
    within VFR_TOL, is not flagged."""
    root, ds, frames = capture
    assert ig.VFR_TOL == 0.25  # the cases above are chosen against it
    vids = tmp_path / "videos"
    vids.mkdir()
    times = {**VFR, **CFR}[case]
    for c, fr in frames.items():
        write_video_av(vids / f"{c}.{ext}", fr, times_ms=times)
    pl = ig.plan(params(root, videos=str(vids)))
    d = np.diff(times)
    for c in ds.camera_names:
        pr = pl.probes[c]
        assert pr.frames == FRAMES
        assert pr.interval_ms == pytest.approx((d.min(), d.max()), abs=1e-6)  # the written intervals, exactly
        flagged = [w for w in pl.warnings if f"{c}.{ext} has a variable frame rate" in w]
        assert pr.vfr == (case in VFR) and len(flagged) == (case in VFR), (case, pr, pl.warnings)
        if flagged:
            assert f"(frame intervals {d.min():.1f}-{d.max():.1f} ms at a nominal {pr.fps:g} fps)" in flagged[0]
    if case in CFR:
        assert not pl.warnings, pl.warnings


def test_one_camera_with_a_dropped_frame(capture, tmp_path):
    """An mp4 camera that skipped a timestamp among constant-rate ones: OpenCV gives its average
    rate (23.5 fps for 25), so the rates disagree; the error says which video is variable-rate."""
    root, ds, frames = capture
    vids = tmp_path / "videos"
    vids.mkdir()
    for c, fr in frames.items():
        write_video_av(vids / f"{c}.mp4", fr, times_ms=VFR["a dropped frame"] if c == "cam02" else CFR["constant"])
    _fails(
        tmp_path,
        params(root, videos=str(vids)),
        r"videos/cam02\.mp4: camera cam02: 23\.5294 fps, but camera cam00 \(.*cam00\.mp4\) has 25 fps "
        r"\(-1\.47 fps\); the cameras must run at one rate; camera cam02's video has a variable frame rate "
        r"\(frame intervals 40\.0-80\.0 ms\), its fps is an average$",
    )


# ------------------------------------------------------------------ image folders and plates
def test_image_folders_and_estimated_plates(capture, tmp_path):
    root, ds, frames = capture
    p = params(
        root, videos=None, images=str(root / "images"), calibration={"file": str(root / "easymocap")}
    )  # no sizes in intri.yml: from the frames
    r = ig.ingest(tmp_path / "ds", p)
    out = Dataset(tmp_path / "ds")
    assert out.info.fps == 25.0 and r["warnings"]  # image folders: 25 fps assumed, and said
    for c in ds.camera_names:
        for t in range(FRAMES):  # PNG: lossless, and in natural order (IMG_2 before IMG_10)
            assert np.array_equal(out.frame(c, t), frames[c][t])
        assert projection_error(out.cameras[c], ds.cameras[c]) <= TOL_PX  # EasyMocap's 6 decimals: ~1e-5 px
        conf = read_mask_u8(tmp_path / "ds" / "ingest" / "plate_confidence" / f"{c}.png") / 255.0
        reliable = conf >= 0.5
        err = np.abs(out.background(c).astype(int) - ds.background(c).astype(int)).max(axis=-1)
        assert np.mean(err[reliable] > 3) < 0.01  # measured: 0 px of the reliable plate off by more than 0
        cover = np.stack([ds.gt_silhouette(c, t) for t in range(FRAMES)]).mean(axis=0)
        unreliable = r["per_camera"][c]["plate"]["unreliable_fraction"]
        assert unreliable == pytest.approx(1 - reliable.mean(), abs=0.002)  # the PNG rounds the confidence
        # the ball never uncovers 0-2.7 % of an image, covers more than half the frames at 11-23 %;
        # the reported unreliable part (0.6-3.1 %) lies between: the temporal mode finds the background
        # wherever it shows in more frames than any one colour of the ball
        assert (cover == 1).mean() - 0.01 <= unreliable <= (cover >= 0.5).mean()


def read_mask_u8(path):
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED).astype(float)


def test_mode_plate_finds_background_the_median_cannot(capture):
    root, ds, frames = capture
    for c in ds.camera_names:
        true = ds.background(c).astype(int)
        cover = np.stack([ds.gt_silhouette(c, t) for t in range(FRAMES)]).mean(axis=0)
        hard = (cover >= 0.5) & (cover < 1)  # the ball covers it in most frames, but not all
        good = {}
        for method in ("median", "mode"):
            plate, conf = ig.estimate_plate(np.stack(frames[c]), 12.0, method)
            err = np.abs(plate.astype(int) - true).max(axis=-1)
            assert np.all(err[cover < 0.5] == 0)  # where the background shows in most frames, both exact
            good[method] = np.mean(err[hard] <= 3)
        # measured: mode right at 65-91 % of those pixels, median at 8-11 %
        assert good["mode"] > 0.6 and good["median"] < 0.15, (c, good)


def test_offsets_range_step_and_resize(capture, tmp_path):
    root, ds, frames = capture
    imgs = tmp_path / "images"
    shutil.copytree(root / "images", imgs)
    for k in range(2):  # cam01 started recording two frames early
        cv2.imwrite(str(imgs / "cam01" / f"IMG_0{k}.png"), np.zeros((120, 160, 3), np.uint8))
    p = params(
        root,
        videos=None,
        images=str(imgs),
        offsets={"cam01": 2},
        cameras=["cam00", "cam01"],
        frames={"start": 1, "stop": 14, "step": 3},
        resize=0.5,
        plates=None,
    )
    r = ig.ingest(tmp_path / "ds", p)
    out = Dataset(tmp_path / "ds")
    assert out.camera_names == ["cam00", "cam01"] and out.num_frames == 5  # source frames 1, 4, 7, 10, 13
    assert r["per_camera"]["cam01"]["first_source_frame"] == 3
    for c in out.camera_names:
        cam = out.cameras[c]
        assert (cam.width, cam.height) == (80, 60)
        assert projection_error(cam, ds.cameras[c], (0.5, 0.5)) <= TOL_PX  # measured ~1e-13 px
        for k, t in enumerate(range(1, 14, 3)):
            ref = cv2.resize(frames[c][t], (80, 60), interpolation=cv2.INTER_AREA)
            assert np.array_equal(out.frame(c, k), ref)


def test_given_plates_are_used_and_checked(capture, tmp_path):
    root, ds, frames = capture
    plates = tmp_path / "plates"
    plates.mkdir()
    for c in ds.camera_names:
        shutil.copy(ds.background_path(c), plates / f"{c}.png")
    r = ig.ingest(tmp_path / "ds", params(root, videos=None, images=str(root / "images"), plates=str(plates)))
    out = Dataset(tmp_path / "ds")
    assert np.array_equal(out.background("cam02"), ds.background("cam02"))
    assert r["per_camera"]["cam02"]["plate"] == {"source": str(plates / "cam02.png")}
    cv2.imwrite(str(plates / "cam02.png"), np.zeros((100, 160, 3), np.uint8))
    with pytest.raises(
        MeshtrackError,
        match=r"plates/cam02\.png: camera cam02: the clean plate is 160x100, "
        r"its frames 160x120",
    ):
        ig.ingest(tmp_path / "ds2", params(root, videos=None, images=str(root / "images"), plates=str(plates)))
    assert not (tmp_path / "ds2").exists()


# ------------------------------------------------------------------ without a scan
def test_without_a_scan_the_visual_hull_is_the_template(capture, tmp_path):
    from meshtrack.evaluation.metrics import signed_volume
    from meshtrack.synthetic.body import mesh_topology

    root, ds, frames = capture
    plates = tmp_path / "plates"
    plates.mkdir()
    for c in ds.camera_names:
        shutil.copy(ds.background_path(c), plates / f"{c}.png")
    p = params(root, videos=None, images=str(root / "images"), scan=None, plates=str(plates), template={"faces": 1500})
    r = ig.ingest(tmp_path / "ds", p, hull={"resolution": 0.02})
    V, F = Dataset(tmp_path / "ds").scan
    topo = mesh_topology(F, len(V))
    assert topo["boundary_edges"] == 0 and topo["components"] == 1 and topo["nonmanifold_edges"] == 0
    assert topo["euler"] == 2  # a sphere's topology, as the ball's
    assert abs(len(F) / 1500 - 1) < 0.1  # measured 1508 faces
    # four cameras in a ring carve a 1 m ball into a rounded box: bigger than the ball, not smaller
    ball = 4 / 3 * np.pi * 0.5**3
    assert 1.2 * ball < signed_volume(V, F) < 1.7 * ball  # measured 1.46 x the ball (1.47 x from the true masks)
    assert r["template"]["source"] == "visual hull of frame 0"


# ------------------------------------------------------------------ bad captures
def _fails(tmp_path, p, pattern):
    with pytest.raises(MeshtrackError, match=pattern) as exc:
        ig.ingest(tmp_path / "out", p)
    assert "\n" not in str(exc.value)  # one line
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_frame_counts_disagree(capture, tmp_path):
    root, ds, frames = capture
    vids = tmp_path / "videos"
    shutil.copytree(root / "videos", vids)
    write_video(vids / "cam02.mp4", frames["cam02"][:13])
    _fails(
        tmp_path,
        params(root, videos=str(vids)),
        r"videos/cam02\.mp4: camera cam02: 13 frames \(offset 0\), but camera cam00 \(.*cam00\.mp4\) has 16 "
        r"\(offset 0\): 3 frame\(s\) fewer; set capture\.frames\.stop \(at most 13\)",
    )
    _fails(
        tmp_path,
        params(root, videos=str(vids), frames={"stop": 15}),
        r"cam02\.mp4: camera cam02: 13 frames \(offset 0\), 2 short of capture\.frames\.stop = 15",
    )


def test_fps_disagree(capture, tmp_path):
    root, ds, frames = capture
    vids = tmp_path / "videos"
    shutil.copytree(root / "videos", vids)
    write_video(vids / "cam03.mp4", frames["cam03"], fps=30.0)
    _fails(
        tmp_path,
        params(root, videos=str(vids)),
        r"videos/cam03\.mp4: camera cam03: 30 fps, but camera cam00 \(.*\) has 25 fps \(\+5 fps\)",
    )


def test_calibration_size_disagrees_with_the_frames(capture, tmp_path):
    root, ds, frames = capture
    calib = write_anipose(tmp_path / "calibration.toml", ds.cameras, sizes={"cam01": (160, 128)})
    _fails(
        tmp_path,
        params(root, calibration={"file": str(calib), "units": "mm"}),
        r"videos/cam01\.mp4: camera cam01: the frames are 160x120 but the calibration .*calibration\.toml "
        r"says 160x128 \(\+0 px wide, \+8 px high\)",
    )


def test_missing_and_stray_videos(capture, tmp_path):
    root, ds, frames = capture
    vids = tmp_path / "videos"
    shutil.copytree(root / "videos", vids)
    (vids / "cam03.mp4").unlink()
    _fails(
        tmp_path,
        params(root, videos=str(vids)),
        r"videos: camera cam03 of the calibration .*calibration\.toml has no video here",
    )
    shutil.copy(root / "videos" / "cam03.mp4", vids / "take1_cam03.mp4")  # matched by its name's end
    shutil.copy(root / "videos" / "cam03.mp4", vids / "cam09.mp4")
    _fails(
        tmp_path, params(root, videos=str(vids)), r"videos/cam09\.mp4: this video matches no camera of the calibration"
    )
    (vids / "cam09.mp4").unlink()
    assert ig.plan(params(root, videos=str(vids))).sources["cam03"].path.name == "take1_cam03.mp4"
    _fails(
        tmp_path,
        params(root, videos=str(vids), cameras=["cam00", "cam07"]),
        r"calibration\.toml: capture\.cameras names camera cam07, which this calibration does not have",
    )


def test_wrong_units_and_unwritable_places(capture, tmp_path):
    root, ds, frames = capture
    _fails(
        tmp_path,
        params(root, calibration={"file": str(root / "calibration.toml"), "units": "m"}),
        r"calibration\.toml: the cameras are .* m apart with units: m.*did you mean units: mm\?",
    )
    with pytest.raises(MeshtrackError, match="would be written into"):
        ig.ingest(root / "images" / "ds", params(root, videos=None, images=str(root / "images")))
    assert not (root / "images" / "ds").exists()


# ------------------------------------------------------------------ the workflow
@pytest.mark.slow
def test_ingest_and_check_through_snakemake(capture, tmp_path):
    from workflow_utils import run_snakemake, write_config

    root, ds, frames = capture
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {
                "take": {
                    "capture": params(
                        root,
                        videos=None,
                        images=str(root / "images"),
                        cameras=["cam00", "cam01", "cam02"],
                        frames={"stop": 8},
                    )
                }
            }
        },
    )
    run_snakemake(tmp_path, cfg, "results/take/check.json")
    summary = json.loads((tmp_path / "results/take/check.json").read_text())
    assert summary["frames"] == 8 and [c["name"] for c in summary["cameras"]] == ["cam00", "cam01", "cam02"]
    # the DAG now takes cameras and frames from the ingest report: nothing to do, nothing decoded
    dry = run_snakemake(tmp_path, cfg, "-n", "results/take/check.json")
    assert "Nothing to be done" in dry.stdout + dry.stderr


# ------------------------------------------------------------------ masks from other tools
def write_masks(folder, ds, n=FRAMES):
    """The true masks as other tools write them: cam00 8-bit 0/255 PNGs named mask_<t+1> (only
    natural order is right), cam01 0/1 PNGs, cam02 16-bit RGBA cut-outs (the frame, alpha the
    mask), cam03 inverted 8-bit JPEGs (255 = background)."""
    for c in ds.camera_names:
        (folder / c).mkdir(parents=True)
    for t in range(n):
        m = {c: ds.gt_silhouette(c, t) for c in ds.camera_names}
        cv2.imwrite(str(folder / "cam00" / f"mask_{t + 1}.png"), np.where(m["cam00"], 255, 0).astype(np.uint8))
        cv2.imwrite(str(folder / "cam01" / f"{t:04d}.png"), m["cam01"].astype(np.uint8))
        rgba = np.dstack(
            [
                cv2.cvtColor(ds.frame("cam02", t), cv2.COLOR_RGB2BGR).astype(np.uint16) * 257,
                np.where(m["cam02"], 65535, 0).astype(np.uint16),
            ]
        )
        cv2.imwrite(str(folder / "cam02" / f"cut_{t}.png"), rgba)
        cv2.imwrite(str(folder / "cam03" / f"bg_{t:03d}.jpg"), np.where(m["cam03"], 0, 255).astype(np.uint8))


def test_masks_from_another_tool_become_the_silhouettes(capture, tmp_path):
    from meshtrack.imaging.silhouettes import use_dataset_silhouettes

    root, ds, frames = capture
    write_masks(tmp_path / "masks", ds)
    p = params(root, videos=None, images=str(root / "images"), masks=str(tmp_path / "masks"))
    r = ig.ingest(tmp_path / "ds", p)
    out = Dataset(tmp_path / "ds")
    assert use_dataset_silhouettes(out, {"source": "auto"})  # the silhouettes stage takes them
    assert not (tmp_path / "ds" / "background").exists()  # masks instead of plates: none estimated
    for c in ("cam00", "cam01", "cam02"):  # lossless masks: exactly the true ones, in natural order
        for t in range(FRAMES):
            assert np.array_equal(out.silhouette(c, t), ds.gt_silhouette(c, t)), (c, t)
    # cam03's inverted JPEGs (mask_invert applies to every camera, so a per-camera run)
    agree = np.mean([out.silhouette("cam03", t) == ds.gt_silhouette("cam03", t) for t in range(FRAMES)])
    assert agree < 0.01  # read without mask_invert, every pixel flipped: measured 0 agree
    m = r["per_camera"]
    assert m["cam00"]["masks"]["full_scale"] == 255 and m["cam01"]["masks"]["full_scale"] == 1
    assert m["cam02"]["masks"]["full_scale"] == 65535 and m["cam02"]["masks"]["alpha"]
    assert m["cam00"]["plate"] == {"none": "masks given"}
    assert "0/1" in (tmp_path / "ds" / "ingest" / "report.md").read_text()

    r = ig.ingest(
        tmp_path / "inv",
        params(
            root,
            videos=None,
            images=str(root / "images"),
            cameras=["cam03"],
            masks={"cam03": str(tmp_path / "masks" / "cam03")},
            mask_invert=True,
        ),
    )
    out = Dataset(tmp_path / "inv")
    for t in range(FRAMES):
        a, b = out.silhouette("cam03", t), ds.gt_silhouette("cam03", t)
        assert (a != b).mean() < 0.002  # JPEG ringing at the outline: measured 0 px wrong


def test_masks_follow_offsets_steps_and_resize(capture, tmp_path):
    root, ds, frames = capture
    write_masks(tmp_path / "masks", ds)
    p = params(
        root,
        cameras=["cam00", "cam02"],
        masks=str(tmp_path / "masks"),
        frames={"start": 1, "stop": 14, "step": 3},
        resize=0.5,
    )
    ig.ingest(tmp_path / "ds", p)
    out = Dataset(tmp_path / "ds")
    for c in out.camera_names:
        for k, t in enumerate(range(1, 14, 3)):
            ref = cv2.resize(ds.gt_silhouette(c, t).astype(np.float32), (80, 60), interpolation=cv2.INTER_AREA) > 0.5
            assert np.array_equal(out.silhouette(c, k), ref), (c, k)


def test_masks_make_the_hull_template(capture, tmp_path):
    from meshtrack.evaluation.metrics import signed_volume

    root, ds, frames = capture
    write_masks(tmp_path / "masks", ds)
    shutil.rmtree(tmp_path / "masks" / "cam03")  # the same for every camera: cam03 not inverted here
    (tmp_path / "masks" / "cam03").mkdir()
    for t in range(FRAMES):
        cv2.imwrite(
            str(tmp_path / "masks" / "cam03" / f"{t}.png"),
            np.where(ds.gt_silhouette("cam03", t), 255, 0).astype(np.uint8),
        )
    p = params(root, masks=str(tmp_path / "masks"), scan=None, template={"faces": 1500})
    r = ig.ingest(tmp_path / "ds", p, hull={"resolution": 0.02})
    V, F = Dataset(tmp_path / "ds").scan
    ball = 4 / 3 * np.pi * 0.5**3
    # the true masks' hull: the rounded box of the plates' case (1.46 x against estimated plates)
    assert 1.3 * ball < signed_volume(V, F) < 1.6 * ball, signed_volume(V, F) / ball  # measured 1.46
    assert r["template"]["source"] == "visual hull of frame 0" and not (tmp_path / "ds" / "background").exists()


def test_bad_masks(capture, tmp_path):
    root, ds, frames = capture
    write_masks(tmp_path / "masks", ds)
    base = dict(videos=None, images=str(root / "images"), masks=str(tmp_path / "masks"))
    shutil.rmtree(tmp_path / "masks" / "cam03")
    _fails(
        tmp_path,
        params(root, **base),
        r"masks: camera cam03 of the calibration .*calibration\.toml has no "
        r"mask folder here",
    )
    write_masks(tmp_path / "m2", ds, n=FRAMES - 1)
    _fails(
        tmp_path,
        params(root, **{**base, "masks": str(tmp_path / "m2")}),
        r"m2/cam00: camera cam00: 15 masks, but its image folder .*images/cam00 has 16 frames \(-1\)",
    )
    (tmp_path / "masks" / "cam03").mkdir()
    for t in range(FRAMES):
        cv2.imwrite(str(tmp_path / "masks" / "cam03" / f"{t}.png"), np.zeros((120 if t != 7 else 100, 160), np.uint8))
    _fails(
        tmp_path,
        params(root, **base),
        r"masks/cam03/7\.png: camera cam03: the mask is 160x100 but the "
        r"camera's frames are 160x120 \(\+0 px wide, -20 px high\)",
    )
    _fails(tmp_path, params(root, **{**base, "mask_threshold": 1.0}), r"mask_threshold .* in \(0, 1\)")


def test_the_hull_template_keeps_its_largest_piece(caplog):
    """Ghosts beside the subject (few cameras) come out of the hull as detached pieces: the
    largest by volume is kept, its vertices in order and oriented outwards, the share dropped said."""
    from geom_meshes import icosphere

    Vs, Fs = icosphere(2, radius=0.5)
    Vb, Fb = icosphere(2, radius=1.0)
    V = np.vstack([Vs + 3.0, Vb])
    F = np.vstack([Fs, Fb[:, ::-1] + len(Vs)])  # the big one inside out
    Vk, Fk, info = ig.largest_piece(V, F)
    assert np.array_equal(Vk, Vb) and np.array_equal(Fk, Fb)
    assert info["pieces"] == 2 and info["dropped"] == 1
    assert info["dropped_volume_share"] == pytest.approx(1 / 9, rel=1e-9)  # 0.5^3 / (1 + 0.5^3)


def test_an_open_hull_template_says_so(monkeypatch):
    """Where even the largest piece is not closed, one line says so and what to do."""
    from geom_meshes import icosphere

    from meshtrack.alignment import hull as hull_mod
    from meshtrack.synthetic import body

    V, F = icosphere(2)
    open_ = F[V[F].mean(axis=1)[:, 2] > -0.5]  # a sphere with its bottom cut off
    monkeypatch.setattr(hull_mod, "visual_hull", lambda *a, **k: hull_mod.Hull(V, open_, {}))
    monkeypatch.setattr(body, "_isotropic", lambda V, F, faces: (V, F))
    with pytest.raises(
        MeshtrackError,
        match=r"the largest piece of the hull template is not one closed oriented "
        r"manifold: .*'boundary_edges': [1-9].*give capture\.scan, or larger "
        r"frames",
    ) as exc:
        ig.template_from_hull([], [], [], [], 1000, masks=[])
    assert "\n" not in str(exc.value)
