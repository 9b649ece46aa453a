"""meshtrack.data.motion: motion.npz written and read back, and malformed files named."""

import numpy as np
import pytest

from meshtrack.data.dataset import Dataset
from meshtrack.data.motion import Motion, read_motion, write_motion
from meshtrack.errors import DatasetError


@pytest.fixture(scope="module")
def ds(ball_dataset):
    return Dataset(ball_dataset)


def test_round_trip_keeps_keys_types_and_values(tmp_path):
    rng = np.random.default_rng(0)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    m = Motion(
        vertices=rng.normal(size=(4, 5, 3)).astype(np.float32),
        faces=faces,
        overlap_error=rng.random(4),
        iterations=np.array([0, 3, 2, 5], dtype=np.int32),
        seconds=rng.random(4),
        times={"render": 1.5, "flow": 2.25},
    )
    p = tmp_path / "motion.npz"
    write_motion(p, m)
    with np.load(p) as z:
        keys = list(z.files)
        assert keys == ["vertices", "faces", "overlap_error", "iterations", "seconds", "time_render", "time_flow"]
        assert z["vertices"].dtype == np.float32 and z["faces"].dtype == np.int32
        assert z["iterations"].dtype == np.int32 and z["overlap_error"].dtype == np.float64
        assert z["time_render"].shape == () and z["time_render"].dtype == np.float64
    back = read_motion(p, n_vertices=5)
    assert back.n_frames == 4 and np.array_equal(back.vertices, m.vertices) and np.array_equal(back.faces, faces)
    assert np.array_equal(back.overlap_error, m.overlap_error) and back.iterations.tolist() == [0, 3, 2, 5]
    assert np.array_equal(back.seconds, m.seconds) and back.times == m.times and back.extra == {}
    assert sorted(q.name for q in tmp_path.iterdir()) == ["motion.npz"]  # written atomically: no temporary left


def test_read_motion_reads_extras_and_rejects_bad_files(tmp_path, ds):
    V, Fc = ds.scan
    gt = np.asarray(ds.gt_vertices)
    p = tmp_path / "motion.npz"
    np.savez(
        p,
        vertices=gt,
        faces=Fc,
        overlap_error=np.zeros(3),
        iterations=np.ones(3),
        seconds=np.ones(3),
        markers=np.arange(5),
    )
    m = read_motion(p, n_vertices=len(V))
    assert m.n_frames == 3 and m.seconds.tolist() == [1, 1, 1] and list(m.extra) == ["markers"]
    cases = {
        "lacks the array 'faces'": dict(vertices=gt),
        "vertices must be": dict(vertices=gt[0], faces=Fc),
        "but the scan has": dict(vertices=gt[:, :10], faces=Fc[:2] * 0),
        "frame 2 holds NaN": dict(vertices=np.where(np.arange(3)[:, None, None] == 2, np.nan, gt), faces=Fc),
        "iterations has 2 entries": dict(vertices=gt, faces=Fc, iterations=np.ones(2)),
        "faces index vertices outside": dict(vertices=gt, faces=Fc + len(V)),
    }
    for message, arrays in cases.items():
        np.savez(p, **arrays)
        with pytest.raises(DatasetError, match=message) as err:
            read_motion(p, n_vertices=len(V))
        assert str(p) in str(err.value)
    with pytest.raises(DatasetError, match="motion file is missing"):
        read_motion(tmp_path / "nope.npz")
