import numpy as np
import pycolmap
import pytest

from meshtrack.data.cameras import Camera, mean_up, scene_center

MODELS = {
    "PINHOLE": [800.0, 780.0, 500.5, 480.25],
    "SIMPLE_PINHOLE": [800.0, 500.5, 480.25],
    "SIMPLE_RADIAL": [800.0, 500.5, 480.25, -0.08],
    "RADIAL": [800.0, 500.5, 480.25, -0.08, 0.02],
    "OPENCV": [800.0, 780.0, 500.5, 480.25, -0.08, 0.02, 0.001, -0.0015],
    "FULL_OPENCV": [800.0, 780.0, 500.5, 480.25, -0.08, 0.02, 0.001, -0.0015, 0.003, 0.01, -0.004, 0.001],
    "OPENCV_FISHEYE": [800.0, 780.0, 500.5, 480.25, 0.05, -0.01, 0.002, -0.001],
}


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return pycolmap.Rotation3d(q[[1, 2, 3, 0]]).matrix()


def make_camera(model, rng):
    return Camera(
        name="cam",
        model=model,
        width=1004,
        height=960,
        params=MODELS[model],
        R=random_rotation(rng),
        t=rng.normal(size=3),
    )


def points_in_view(cam, rng, n=500):
    """World points in front of ``cam`` projecting well inside the image."""
    xn = rng.uniform(-0.45, 0.45, size=(n, 2))
    z = rng.uniform(1.5, 6.0, size=n)
    Xc = np.hstack([xn * z[:, None], z[:, None]])
    return (Xc - cam.t) @ cam.R  # R^T (Xc - t)


@pytest.mark.parametrize("model", list(MODELS))
def test_projection_matches_pycolmap(model):
    rng = np.random.default_rng(1)
    cam = make_camera(model, rng)
    X = points_in_view(cam, rng)
    uv, depth = cam.project(X)
    # pycolmap's own projection, point by point through the image pose
    pc, pose = cam.to_colmap()
    for i in range(0, len(X), 50):
        Xc = pose * X[i]
        ref = pc.img_from_cam(Xc)
        np.testing.assert_allclose(uv[i], ref, atol=1e-9)
        assert depth[i] == pytest.approx(Xc[2])
    # and the vectorised call agrees with pycolmap on all points at once
    Xc_all = X @ cam.R.T + cam.t
    np.testing.assert_allclose(uv, pc.img_from_cam(Xc_all), atol=1e-9)


@pytest.mark.parametrize("model", list(MODELS))
def test_jacobian_matches_finite_differences(model):
    rng = np.random.default_rng(2)
    cam = make_camera(model, rng)
    X = points_in_view(cam, rng, 200)
    J = cam.jacobian(X)
    h = 1e-6
    num = np.empty_like(J)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        num[:, :, a] = (cam.project(X + e)[0] - cam.project(X - e)[0]) / (2 * h)
    scale = np.abs(num).max()
    assert np.abs(J - num).max() < 1e-5 * scale


def test_pixel_centre_convention():
    """The centre of the top-left pixel is (0.5, 0.5): a ray through it hits there."""
    cam = Camera(name="c", model="PINHOLE", width=4, height=3, params=[2.0, 2.0, 2.0, 1.5], R=np.eye(3), t=np.zeros(3))
    # Principal point (2, 1.5) is the image centre: the optical axis projects there.
    uv, _ = cam.project(np.array([[0.0, 0.0, 5.0]]))
    np.testing.assert_allclose(uv[0], [2.0, 1.5])
    d = cam.pixel_directions
    assert d.shape == (3, 4, 3)
    # pixel (row 0, col 0) has centre (0.5, 0.5): normalised ((0.5-2)/2, (0.5-1.5)/2)
    np.testing.assert_allclose(d[0, 0], [-0.75, -0.5, 1.0], atol=1e-7)
    uv, _ = cam.project(d[0, 0][None].astype(float) * 3.0)
    np.testing.assert_allclose(uv[0], [0.5, 0.5], atol=1e-9)


@pytest.mark.parametrize("model", ["PINHOLE", "OPENCV", "FULL_OPENCV"])
def test_rays_round_trip(model):
    rng = np.random.default_rng(3)
    cam = make_camera(model, rng)
    uv = rng.uniform([50, 50], [950, 900], size=(300, 2))
    origin, d = cam.rays(uv)
    np.testing.assert_allclose(origin, cam.center)
    depth = rng.uniform(1, 5, size=300)
    X = origin + d * depth[:, None]
    uv2, depth2 = cam.project(X)
    np.testing.assert_allclose(uv2, uv, atol=1e-6)
    np.testing.assert_allclose(depth2, depth, rtol=1e-9)


def test_projection_matrix_and_centre():
    rng = np.random.default_rng(4)
    cam = make_camera("PINHOLE", rng)
    X = points_in_view(cam, rng, 50)
    h = np.hstack([X, np.ones((50, 1))]) @ cam.P.T
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], cam.project(X)[0], atol=1e-9)
    np.testing.assert_allclose(cam.P @ np.append(cam.center, 1.0), 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="distortion"):
        _ = make_camera("OPENCV", rng).P


def test_behind_camera_is_nan():
    cam = Camera.look_at("c", [0, 0, 0], [0, 0, 1], [0, -1, 0], 100, 100, 50.0)
    uv, depth = cam.project(np.array([[0, 0, -1.0], [0, 0, 1.0]]))
    assert np.isnan(uv[0]).all() and depth[0] < 0
    np.testing.assert_allclose(uv[1], [50, 50])


def test_undistort_image_matches_pinhole_projection():
    """A point's pixel in the undistorted image is its pinhole projection."""
    rng = np.random.default_rng(5)
    cam = Camera.look_at(
        "c", [0, -3, 0], [0, 0, 0], [0, 0, 1], 320, 240, 300.0, model="OPENCV", distortion=[-0.2, 0.05, 0.001, 0.001]
    )
    pin = cam.undistorted()
    # an image that encodes its own pixel coordinates (column, row): linear, so bilinear is exact
    cols, rows = np.meshgrid(np.arange(320, dtype=np.float32), np.arange(240, dtype=np.float32))
    coded = np.dstack([cols, rows, np.zeros_like(cols)])
    und = cam.undistort_image(coded, pin)
    X = points_in_view(pin, rng, 100) * 0.4
    uv_pin, _ = pin.project(X)
    uv_dist, _ = cam.project(X)
    keep = pin.in_image(uv_pin, margin=20) & cam.in_image(uv_dist, margin=20)
    ij = np.floor(uv_pin[keep]).astype(int)
    # sampled at the undistorted pixel centre, the coded image holds the distorted
    # image's (OpenCV index) coordinates of the same ray
    _, d = pin.rays(ij + 0.5)
    src, _ = cam.project(pin.center + d)
    got = und[ij[:, 1], ij[:, 0], :2]
    np.testing.assert_allclose(got, src - 0.5, atol=1e-2)


def test_scene_centre_and_up_of_a_ring():
    cams = []
    for k in range(6):
        a = 2 * np.pi * k / 6
        eye = np.array([3 * np.cos(a), 3 * np.sin(a), 1.0]) + [0.2, -0.1, 0.4]
        cams.append(Camera.look_at(f"c{k}", eye, [0.2, -0.1, 0.4], [0, 0, 1], 100, 100, 80.0))
    np.testing.assert_allclose(scene_center(cams), [0.2, -0.1, 0.4], atol=1e-9)
    up = mean_up(cams)
    assert up @ np.array([0, 0, 1.0]) > 0.9


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="takes 4 parameters"):
        Camera(name="c", model="PINHOLE", width=10, height=10, params=[1, 2, 3], R=np.eye(3), t=np.zeros(3))
    with pytest.raises(ValueError, match="rotation"):
        Camera(name="c", model="PINHOLE", width=10, height=10, params=[1, 1, 5, 5], R=2 * np.eye(3), t=np.zeros(3))
