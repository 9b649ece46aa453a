"""meshtrack.imaging.sampling: the signed distance's sign convention and exact bilinear sampling."""

import numpy as np
import pytest

from meshtrack.imaging.sampling import sample_bilinear, sample_image, signed_distance


def disc(h=41, w=41, r=10.0):
    """A disc of radius r around the image centre, in pixel-centre coordinates."""
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    return np.hypot(x - w / 2, y - h / 2) <= r


@pytest.mark.parametrize("precise", [True, False])
def test_signed_distance_of_a_disc_is_negative_inside_positive_outside(precise):
    m = disc()
    s = signed_distance(m, precise=precise)
    assert s.dtype == np.float32 and s.shape == m.shape
    assert (s[m] < 0).all() and (s[~m] > 0).all()
    # the pixels on either side of the contour: -0.5 inside, +0.5 outside
    assert s[20, 10] == -0.5 and s[20, 9] == 0.5
    # the nearest pixels outside the centre pixel (20, 20) are 10 and 1 pixels off in x and y
    assert s[20, 20] == pytest.approx(0.5 - np.sqrt(101.0), abs=1e-5 if precise else 0.2)
    # a corner is about 28.3 - 10 pixels away from the disc
    assert s[0, 0] == pytest.approx(np.hypot(20, 20) - 10.0, abs=1.0)


def test_bilinear_sampling_of_a_linear_ramp_is_exact():
    H, W = 7, 9
    x, y = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    ramp = 2.0 * x - 3.0 * y + 1.0  # value at the pixel centres
    rng = np.random.default_rng(0)
    uv = np.column_stack([rng.uniform(0.5, W - 0.5, 200), rng.uniform(0.5, H - 0.5, 200)])
    expect = 2.0 * uv[:, 0] - 3.0 * uv[:, 1] + 1.0
    assert np.allclose(sample_bilinear(ramp, uv), expect, rtol=0, atol=1e-12)
    # the OpenCV path: positions quantised to 1/32 pixel
    got = sample_image(ramp.astype(np.float32), uv.astype(np.float32))
    assert got.shape == (200,) and np.abs(got - expect).max() <= 5 / 32
    # outside the image: fill for sample_bilinear, the border's value with clip
    assert np.isnan(sample_bilinear(ramp, [[-1.0, 3.0]]))[0]
    assert sample_image(ramp.astype(np.float32), np.array([[-50.0, 0.5]]), clip=True)[0] == pytest.approx(ramp[0, 0])
    assert sample_image(ramp.astype(np.float32), np.zeros((0, 2))).shape == (0,)
