import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import make_ball_dataset, ring_cameras

from meshtrack.data.dataset import Dataset, DatasetWriter, image_size
from meshtrack.errors import DatasetError


def tree_digest(root: Path) -> dict:
    return {
        str(p.relative_to(root)): (p.stat().st_mtime_ns, hashlib.md5(p.read_bytes()).hexdigest())
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def copy(ball_dataset, tmp_path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(ball_dataset, dst)
    return dst


def test_reads_back_what_was_written(tmp_path):
    cams, V, F, gt = make_ball_dataset(
        tmp_path / "d", model="OPENCV", distortion=[-0.05, 0.01, 0.001, 0.0], binary=True, silhouettes=True
    )
    ds = Dataset(tmp_path / "d")
    assert ds.camera_names == list(cams) and ds.num_frames == 3 and ds.info.fps == 25
    for name, cam in cams.items():
        got = ds.cameras[name]
        assert got.model == "OPENCV" and (got.width, got.height) == (cam.width, cam.height)
        np.testing.assert_allclose(got.params, cam.params)
        np.testing.assert_allclose(got.R, cam.R, atol=1e-12)
        np.testing.assert_allclose(got.t, cam.t, atol=1e-12)
    Vr, Fr = ds.scan
    np.testing.assert_allclose(Vr, V, atol=1e-6)  # float32 PLY
    np.testing.assert_array_equal(Fr, F)
    np.testing.assert_array_equal(ds.gt_vertices, gt)
    img = ds.frame("cam01", 2)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert ds.silhouette("cam01", 2).dtype == bool
    np.testing.assert_array_equal(ds.silhouette("cam01", 2), ds.gt_silhouette("cam01", 2))
    assert ds.background("cam00").shape == (120, 160, 3)


def test_text_calibration_round_trip(ball_dataset):
    ds = Dataset(ball_dataset)
    assert (ball_dataset / "calibration" / "cameras.txt").is_file()
    c = ds.cameras["cam02"]
    assert c.model == "PINHOLE"
    # frames are lazily read: nothing decoded at open time, the same pixels on every read
    np.testing.assert_array_equal(ds.frame("cam02", 0), ds.frame("cam02", 0))


def test_reading_never_writes(ball_dataset):
    before = tree_digest(ball_dataset)
    ds = Dataset(ball_dataset)
    ds.validate_all()
    _ = ds.scan, ds.gt_vertices, ds.frame("cam00", 1)
    assert tree_digest(ball_dataset) == before


def edit_yaml(root, **changes):
    p = root / "sequence.yaml"
    d = yaml.safe_load(p.read_text())
    d.update(changes)
    p.write_text(yaml.safe_dump(d))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"format": 2}, "unknown format version 2"),
        ({"frames": 5}, "frame is missing"),
        ({"frames": 2}, "frames count mismatch: sequence.yaml says 2 frames"),
        ({"cameras": ["cam00", "cam01", "cam09"]}, "camera 'cam09' is listed in sequence.yaml but has no image"),
        ({"units": "mm"}, "units must be 'm'"),
    ],
)
def test_bad_sequence_yaml(ball_dataset, tmp_path, change, message):
    root = copy(ball_dataset, tmp_path)
    edit_yaml(root, **change)
    with pytest.raises(DatasetError, match=message):
        Dataset(root)


def test_missing_frame_names_the_file(ball_dataset, tmp_path):
    root = copy(ball_dataset, tmp_path)
    (root / "frames" / "cam01" / "000001.png").unlink()
    with pytest.raises(DatasetError) as e:
        Dataset(root)
    assert "frames/cam01/000001.png" in str(e.value)


def test_a_frame_gone_after_the_listing_is_named_missing(ball_dataset, tmp_path):
    # a stage that skips the listing (check_frames=False) and finds a frame deleted under it
    root = copy(ball_dataset, tmp_path)
    ds = Dataset(root, check_frames=False)
    cam = ds.camera_names[1]
    (root / "frames" / cam / "000001.png").unlink()
    with pytest.raises(DatasetError, match=rf"frames/{cam}/000001.png: is missing$"):
        ds.frame(cam, 1)


def test_camera_without_frames(ball_dataset, tmp_path):
    root = copy(ball_dataset, tmp_path)
    shutil.rmtree(root / "frames" / "cam03")
    with pytest.raises(DatasetError, match=r"frames/cam03: frame folder is missing"):
        Dataset(root)


def test_wrong_frame_size(ball_dataset, tmp_path):
    import cv2

    root = copy(ball_dataset, tmp_path)
    cv2.imwrite(str(root / "frames" / "cam00" / "000002.png"), np.zeros((60, 80, 3), np.uint8))
    with pytest.raises(DatasetError, match=r"000002.png: frame is 80x60 but camera cam00 is calibrated at 160x120"):
        Dataset(root)


def test_unreadable_image(ball_dataset, tmp_path):
    root = copy(ball_dataset, tmp_path)
    p = root / "frames" / "cam00" / "000001.png"
    p.write_bytes(p.read_bytes()[:40])  # header intact, data truncated
    ds = Dataset(root)  # header checks pass
    with pytest.raises(DatasetError, match="000001.png: cannot be decoded"):
        ds.frame("cam00", 1)
    with pytest.raises(DatasetError, match="cannot be decoded"):
        ds.validate_all()
    p.write_bytes(b"garbage")
    with pytest.raises(DatasetError, match="000001.png: not a readable PNG or JPEG"):
        Dataset(root)


def test_bad_scans(ball_dataset, tmp_path):
    root = copy(ball_dataset, tmp_path)
    ds = Dataset(root)
    scan = root / "scan.ply"
    scan.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
    )
    with pytest.raises(DatasetError, match="scan.ply: has no faces"):
        _ = Dataset(root).scan
    scan.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
    )
    with pytest.raises(DatasetError, match="polygons other than triangles"):
        _ = Dataset(root).scan
    scan.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"
    )
    with pytest.raises(DatasetError, match="NaN"):
        _ = Dataset(root).scan
    assert ds is not None


def test_missing_background_and_calibration(ball_dataset, tmp_path):
    root = copy(ball_dataset, tmp_path)
    (root / "background" / "cam02.png").unlink()
    with pytest.raises(DatasetError, match="background/cam02.png: background plate is missing"):
        Dataset(root)
    shutil.rmtree(root / "calibration")
    with pytest.raises(DatasetError, match="calibration folder is missing"):
        Dataset(root)


def test_not_a_dataset(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        Dataset(tmp_path / "nope")
    with pytest.raises(DatasetError, match="sequence.yaml is missing"):
        Dataset(tmp_path)


def test_writer_is_atomic(tmp_path):
    cams = ring_cameras(2, 32, 24)
    target = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with DatasetWriter(target, cams, fps=25, frames=2) as w:
            w.write_frame("cam00", 0, np.zeros((24, 32, 3), np.uint8))
            raise RuntimeError("interrupted")
    assert not target.exists()
    assert not list(tmp_path.iterdir())  # no temporary left behind
    # incomplete: leaving the block without writing every frame is an error, and nothing appears
    with pytest.raises(DatasetError):
        with DatasetWriter(target, cams, fps=25, frames=2) as w:
            w.write_frame("cam00", 0, np.zeros((24, 32, 3), np.uint8))
    assert not target.exists()


def test_image_size_jpeg(tmp_path):
    import cv2

    p = tmp_path / "a.jpg"
    cv2.imwrite(str(p), np.zeros((37, 53, 3), np.uint8))
    assert image_size(p) == (53, 37)


def test_outputs_get_normal_permissions(tmp_path):
    import os

    from meshtrack.data.atomic import write_json

    write_json(tmp_path / "a.json", {"x": 1})
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o666 & ~mask


def test_gt_frames_read_one_frame_at_a_time(ball_dataset, tmp_path):
    """gt_frames[t] is gt_vertices[t] exactly, without mapping the file; [:n] is the first n
    frames; a truncated file is named."""
    ds = Dataset(ball_dataset)
    gt, fr = ds.gt_vertices, ds.gt_frames
    assert fr.shape == gt.shape and len(fr) == 3
    for t in range(3):
        a = fr[t]
        assert not isinstance(a, np.memmap) and a.dtype == np.float32
        assert np.array_equal(a, gt[t])
    assert np.array_equal(fr[-1], gt[2])
    head = fr[:2]
    assert head.shape == (2,) + gt.shape[1:]
    assert np.array_equal(np.asarray(head), gt[:2])
    with pytest.raises(IndexError):
        head[2]
    with pytest.raises(IndexError):
        fr[1:3]
    copy = tmp_path / "ball"
    shutil.copytree(ball_dataset, copy)
    p = copy / "ground_truth" / "vertices.npy"
    size = p.stat().st_size
    ds2 = Dataset(copy)
    fr2 = ds2.gt_frames  # opened (and checked) while the file is whole
    with open(p, "r+b") as f:
        f.truncate(size - 10)
    with pytest.raises(DatasetError, match="truncated"):
        fr2[2]
