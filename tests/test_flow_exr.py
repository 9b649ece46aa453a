"""meshtrack.data.flow_exr: flow fields survive a write and read bit for bit, NaN included."""

import numpy as np
import pytest

from meshtrack.data.flow_exr import read_flow, write_flow
from meshtrack.errors import DatasetError


def test_round_trip_is_bit_exact_with_nan(tmp_path):
    rng = np.random.default_rng(0)
    flow = (rng.normal(0, 20, (37, 53, 2))).astype(np.float32)
    flow[0, 0] = [np.nan, np.nan]
    flow[5, 7, 1] = np.nan
    flow[1, 2] = [np.inf, -np.inf]
    flow[2, 3] = [-0.0, 1e-40]  # negative zero and a denormal
    flow[3, 4] = [np.finfo(np.float32).max, np.finfo(np.float32).tiny]
    p = tmp_path / "f" / "000000.exr"
    write_flow(p, flow)
    back = read_flow(p)
    assert back.dtype == np.float32 and back.shape == flow.shape
    np.testing.assert_array_equal(back.view(np.uint32), flow.view(np.uint32))
    assert [x.name for x in p.parent.iterdir()] == ["000000.exr"]  # no temporary left behind


def test_round_trip_of_non_contiguous_and_float64(tmp_path):
    flow = np.arange(2 * 6 * 4, dtype=np.float64).reshape(6, 4, 2)[:, ::-1] / 7
    write_flow(tmp_path / "a.exr", flow)
    np.testing.assert_array_equal(read_flow(tmp_path / "a.exr"), flow.astype(np.float32))


def test_errors_name_the_file(tmp_path):
    with pytest.raises(DatasetError, match="missing"):
        read_flow(tmp_path / "none.exr")
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"not an exr")
    with pytest.raises(DatasetError, match="bad.exr: not a readable OpenEXR"):
        read_flow(bad)
    with pytest.raises(ValueError, match="must be"):
        write_flow(tmp_path / "c.exr", np.zeros((4, 4, 3), np.float32))


def test_wrong_channels_are_rejected(tmp_path):
    import OpenEXR

    p = tmp_path / "rgb.exr"
    with OpenEXR.File(
        {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"R": np.zeros((3, 3), np.float32)}
    ) as f:
        f.write(str(p))
    with pytest.raises(DatasetError, match="channels 'u' and 'v'"):
        read_flow(p)
