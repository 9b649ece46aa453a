"""Calibrated cameras: COLMAP models through pycolmap, vectorised projection.

Conventions (DATASET.md): ``x_cam = R @ X_world + t`` (COLMAP's cam_from_world),
the camera looks down +z, image x to the right and y down, and the centre of the
top-left pixel is at (0.5, 0.5). Pixel (row j, column i) therefore has its
centre at ``(i + 0.5, j + 0.5)``; functions taking "pixel coordinates" use this
continuous convention. Note that OpenCV's remap and most numpy indexing put the
centre of pixel (0, 0) at (0, 0): subtract 0.5 when crossing over.

Projection and unprojection go through pycolmap, so every COLMAP model (with its
distortion) is honoured. The 2x3 Jacobian of the projection is analytic for the
pinhole part; the distortion's 2x2 Jacobian is exact for the models implemented
in numpy here (complex-step differentiation of the same formulas COLMAP uses)
and a central difference through pycolmap for the others.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pycolmap

# Models without distortion: projection is exactly K [R | t].
UNDISTORTED_MODELS = {"SIMPLE_PINHOLE", "PINHOLE"}


def _distort_numpy(model: str, params: np.ndarray, u, v):
    """Apply COLMAP's distortion of ``model`` to normalised coordinates (u, v).

    Works on real or complex arrays (for complex-step derivatives). Returns the
    distorted normalised coordinates, or None if the model is not implemented.
    Formulas as in colmap/sensor/models.h.
    """
    if model in UNDISTORTED_MODELS:
        return u, v
    r2 = u * u + v * v
    if model == "SIMPLE_RADIAL":
        k = params[3]
        radial = k * r2
        return u + u * radial, v + v * radial
    if model == "RADIAL":
        k1, k2 = params[3], params[4]
        radial = k1 * r2 + k2 * r2 * r2
        return u + u * radial, v + v * radial
    if model == "OPENCV":
        k1, k2, p1, p2 = params[4:8]
        uv = u * v
        radial = k1 * r2 + k2 * r2 * r2
        du = u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u * u)
        dv = v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v * v)
        return u + du, v + dv
    if model == "FULL_OPENCV":
        k1, k2, p1, p2, k3, k4, k5, k6 = params[4:12]
        uv = u * v
        r4 = r2 * r2
        r6 = r4 * r2
        radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6)
        du = u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u * u) - u
        dv = v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v * v) - v
        return u + du, v + dv
    return None


def _focal_and_centre(model: str, params: np.ndarray) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of a COLMAP model's parameter vector."""
    if model.startswith("SIMPLE") or model in {"RADIAL", "RADIAL_FISHEYE"}:
        return float(params[0]), float(params[0]), float(params[1]), float(params[2])
    return float(params[0]), float(params[1]), float(params[2]), float(params[3])


@dataclass
class Camera:
    """A calibrated camera: intrinsics (any COLMAP model) and pose.

    ``R`` (3, 3) float64 and ``t`` (3,) float64 map world to camera coordinates.
    """

    name: str
    model: str
    width: int
    height: int
    params: np.ndarray
    R: np.ndarray
    t: np.ndarray
    _colmap: pycolmap.Camera = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        self.params = np.asarray(self.params, dtype=np.float64).copy()
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3).copy()
        self.t = np.asarray(self.t, dtype=np.float64).reshape(3).copy()
        self.width, self.height = int(self.width), int(self.height)
        if self._colmap is None:
            cam = pycolmap.Camera.create_from_model_name(1, self.model, 1.0, self.width, self.height)
            if len(cam.params) != len(self.params):
                raise ValueError(
                    f"camera {self.name}: model {self.model} takes {len(cam.params)} parameters "
                    f"({cam.params_info}), got {len(self.params)}"
                )
            cam.params = self.params
            self._colmap = cam
        if not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6) or np.linalg.det(self.R) < 0:
            raise ValueError(f"camera {self.name}: R is not a rotation matrix")

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_colmap(cls, name: str, camera: pycolmap.Camera, image: pycolmap.Image) -> Camera:
        """Build from a pycolmap camera and the registered image that uses it."""
        pose = image.cam_from_world()
        M = pose.matrix()
        return cls(
            name=name,
            model=camera.model_name,
            width=camera.width,
            height=camera.height,
            params=np.array(camera.params),
            R=M[:, :3],
            t=M[:, 3],
        )

    @classmethod
    def look_at(
        cls, name: str, eye, target, up, width: int, height: int, focal: float, model: str = "PINHOLE", distortion=()
    ) -> Camera:
        """A camera at ``eye`` looking at ``target`` with ``up`` pointing up in the image.

        ``distortion`` holds the model's extra parameters after (fx, fy, cx, cy)
        or (f, cx, cy); the principal point is the image centre.
        """
        eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
        z = target - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, up)  # image right; y = z x x then points down in the image
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.stack([x, y, z])
        t = -R @ eye
        cx, cy = width / 2.0, height / 2.0
        if model.startswith("SIMPLE") or model in {"RADIAL", "RADIAL_FISHEYE"}:
            params = [focal, cx, cy, *distortion]
        else:
            params = [focal, focal, cx, cy, *distortion]
        return cls(name=name, model=model, width=width, height=height, params=params, R=R, t=t)

    def to_colmap(self, camera_id: int = 1) -> tuple[pycolmap.Camera, pycolmap.Rigid3d]:
        """The pycolmap camera (with ``camera_id``) and cam_from_world pose."""
        cam = pycolmap.Camera.create_from_model_name(camera_id, self.model, 1.0, self.width, self.height)
        cam.params = self.params
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(self.R), self.t)
        return cam, pose

    def resized(self, width: int, height: int) -> Camera:
        """The same camera for its images resized to ``width`` x ``height`` (edges on edges, as
        cv2.resize maps them): focal lengths and principal point scale by new/old size per axis,
        distortion (in normalised coordinates) is unchanged. COLMAP's Camera.rescale; a model with
        one focal length takes the mean of the two scales, so its aspect must be kept."""
        cam, _ = self.to_colmap()
        sx, sy = width / self.width, height / self.height
        if self.model.startswith("SIMPLE") or self.model in {"RADIAL", "RADIAL_FISHEYE"}:
            if abs(sx - sy) > 1e-9 * max(sx, sy):
                raise ValueError(
                    f"camera {self.name}: model {self.model} has one focal length, so its "
                    f"images must keep their aspect ({self.width}x{self.height} -> "
                    f"{width}x{height} scales x by {sx:.6g}, y by {sy:.6g})"
                )
        cam.rescale(int(width), int(height))
        return Camera(
            name=self.name,
            model=self.model,
            width=int(width),
            height=int(height),
            params=np.array(cam.params),
            R=self.R,
            t=self.t,
        )

    # ---------------------------------------------------------------- geometry
    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates, (3,)."""
        return -self.R.T @ self.t

    @property
    def is_undistorted(self) -> bool:
        return self.model in UNDISTORTED_MODELS

    @property
    def focal(self) -> tuple[float, float]:
        fx, fy, _, _ = _focal_and_centre(self.model, self.params)
        return fx, fy

    @property
    def principal_point(self) -> tuple[float, float]:
        _, _, cx, cy = _focal_and_centre(self.model, self.params)
        return cx, cy

    @property
    def K(self) -> np.ndarray:
        """3x3 calibration matrix of the pinhole part (distortion excluded)."""
        fx, fy, cx, cy = _focal_and_centre(self.model, self.params)
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def P(self) -> np.ndarray:
        """3x4 projection matrix K [R | t]; only exact for undistorted models."""
        if not self.is_undistorted:
            raise ValueError(
                f"camera {self.name}: model {self.model} has lens distortion, "
                "so it has no 3x4 projection matrix; use undistorted() first"
            )
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def up(self) -> np.ndarray:
        """World direction that points up in this camera's image, (3,)."""
        return -self.R[1]

    @property
    def viewing_direction(self) -> np.ndarray:
        """World direction of the optical axis, (3,)."""
        return self.R[2]

    def world_to_cam(self, X: np.ndarray) -> np.ndarray:
        """(N, 3) world points to (N, 3) camera coordinates."""
        return np.asarray(X, dtype=np.float64) @ self.R.T + self.t

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project (N, 3) world points: pixels (N, 2) float64 and depths (N,).

        Depth is the z coordinate in the camera frame. Points with depth <= 0
        get NaN pixels.
        """
        Xc = self.world_to_cam(X)
        uv = self._colmap.img_from_cam(np.ascontiguousarray(Xc), check_cheirality=True)
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        return uv, Xc[:, 2]

    def _distortion_jacobian(self, xn: np.ndarray) -> np.ndarray:
        """(N, 2, 2) Jacobian of pixel coordinates w.r.t. normalised coordinates."""
        n = len(xn)
        fx, fy, _, _ = _focal_and_centre(self.model, self.params)
        if self.is_undistorted:
            J = np.zeros((n, 2, 2))
            J[:, 0, 0], J[:, 1, 1] = fx, fy
            return J
        h = 1e-20
        u, v = xn[:, 0].astype(complex), xn[:, 1].astype(complex)
        du = _distort_numpy(self.model, self.params, u + 1j * h, v)
        if du is not None:
            dv = _distort_numpy(self.model, self.params, u, v + 1j * h)
            J = np.empty((n, 2, 2))
            J[:, 0, 0] = fx * du[0].imag / h
            J[:, 1, 0] = fy * du[1].imag / h
            J[:, 0, 1] = fx * dv[0].imag / h
            J[:, 1, 1] = fy * dv[1].imag / h
            return J
        # Any other model: central differences through pycolmap's own projection.
        step = 1e-6
        J = np.empty((n, 2, 2))
        ones = np.ones((n, 1))
        for a in range(2):
            e = np.zeros(2)
            e[a] = step
            plus = self._colmap.img_from_cam(np.hstack([xn + e, ones]), check_cheirality=False)
            minus = self._colmap.img_from_cam(np.hstack([xn - e, ones]), check_cheirality=False)
            J[:, :, a] = (np.asarray(plus) - np.asarray(minus)) / (2 * step)
        return J

    def jacobian(self, X: np.ndarray) -> np.ndarray:
        """(N, 2, 3) Jacobian of the pixel position w.r.t. the world point.

        ``d(pixel)/dX = D(xn) @ dxn/dXc @ R`` with xn = (x/z, y/z) the normalised
        coordinates and D the Jacobian of distortion and intrinsics.
        """
        Xc = self.world_to_cam(X)
        z = Xc[:, 2]
        xn = Xc[:, :2] / z[:, None]
        dn = np.zeros((len(Xc), 2, 3))
        dn[:, 0, 0] = 1.0 / z
        dn[:, 1, 1] = 1.0 / z
        dn[:, 0, 2] = -xn[:, 0] / z
        dn[:, 1, 2] = -xn[:, 1] / z
        return self._distortion_jacobian(xn) @ dn @ self.R

    def normalized_from_pixels(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) pixels to (N, 2) undistorted normalised coordinates (x/z, y/z)."""
        xn = self._colmap.cam_from_img(np.ascontiguousarray(uv, dtype=np.float64))
        return np.asarray(xn, dtype=np.float64).reshape(-1, 2)

    def rays(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Viewing rays of (N, 2) pixels: origin (3,) and world directions (N, 3).

        Directions are scaled so their camera-frame z component is 1: the ray
        parameter of a point is its depth.
        """
        xn = self.normalized_from_pixels(uv)
        d_cam = np.hstack([xn, np.ones((len(xn), 1))])
        return self.center, d_cam @ self.R

    @cached_property
    def pixel_directions(self) -> np.ndarray:
        """World ray directions (H, W, 3) float32 of every pixel centre (z_cam = 1)."""
        i, j = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        _, d = self.rays(np.stack([i.ravel(), j.ravel()], axis=1))
        return d.reshape(self.height, self.width, 3).astype(np.float32)

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel coordinates inside the image (NaN is outside)."""
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= margin)
                & (uv[:, 0] <= self.width - margin)
                & (uv[:, 1] >= margin)
                & (uv[:, 1] <= self.height - margin)
            )

    # ---------------------------------------------------------------- undistortion
    def undistorted(self) -> Camera:
        """The pinhole camera with this camera's focal lengths, centre, size and pose."""
        fx, fy, cx, cy = _focal_and_centre(self.model, self.params)
        return Camera(
            name=self.name,
            model="PINHOLE",
            width=self.width,
            height=self.height,
            params=[fx, fy, cx, cy],
            R=self.R,
            t=self.t,
        )

    def undistortion_maps(self, target: Camera | None = None) -> tuple[np.ndarray, np.ndarray]:
        """cv2.remap maps (H, W) float32 taking this camera's image to ``target``.

        ``target`` defaults to :meth:`undistorted`; it must share the pose.
        """
        target = target or self.undistorted()
        i, j = np.meshgrid(np.arange(target.width) + 0.5, np.arange(target.height) + 0.5)
        xn = target.normalized_from_pixels(np.stack([i.ravel(), j.ravel()], axis=1))
        src = np.asarray(self._colmap.img_from_cam(np.hstack([xn, np.ones((len(xn), 1))]), check_cheirality=False))
        src = src.reshape(target.height, target.width, 2) - 0.5  # to OpenCV's pixel-index frame
        return src[..., 0].astype(np.float32), src[..., 1].astype(np.float32)

    def undistort_image(
        self, image: np.ndarray, target: Camera | None = None, interpolation: int | None = None
    ) -> np.ndarray:
        """Resample ``image`` (H, W[, C]) taken by this camera into ``target`` (pinhole)."""
        import cv2

        mx, my = self.undistortion_maps(target)
        interp = cv2.INTER_LINEAR if interpolation is None else interpolation
        return cv2.remap(image, mx, my, interp, borderMode=cv2.BORDER_CONSTANT)

    # ---------------------------------------------------------------- serialisation
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "model": self.model,
            "width": self.width,
            "height": self.height,
            "params": self.params.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "center": self.center.tolist(),
        }


def scene_center(cameras: list[Camera]) -> np.ndarray:
    """Least-squares point closest to every camera's optical axis, (3,).

    For a ring of cameras looking inward this is the centre of the capture area.
    """
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for cam in cameras:
        d = cam.viewing_direction
        M = np.eye(3) - np.outer(d, d)
        A += M
        b += M @ cam.center
    return np.linalg.lstsq(A, b, rcond=None)[0]


def mean_up(cameras: list[Camera]) -> np.ndarray:
    """Unit world up direction: the mean of the cameras' image-up vectors, (3,)."""
    u = np.mean([c.up for c in cameras], axis=0)
    return u / np.linalg.norm(u)


# Models whose projection is not a pinhole with polynomial distortion: no field-of-view or
# distortion-size limits apply to them (their parameters are checked for sign and finiteness).
FISHEYE_MODELS = {
    "SIMPLE_RADIAL_FISHEYE",
    "RADIAL_FISHEYE",
    "OPENCV_FISHEYE",
    "THIN_PRISM_FISHEYE",
    "RAD_TAN_THIN_PRISM_FISHEYE",
    "FOV",
    "SIMPLE_FISHEYE",
    "FISHEYE",
    "EUCM",
    "EQUIRECTANGULAR",
    "SIMPLE_DIVISION",
    "DIVISION",
}
MAX_FOV_DEG = 150.0  # widest field of view (across the image width) of a non-fisheye model
PRINCIPAL_POINT_MARGIN = 0.1  # the principal point may lie this fraction of the size outside the image
MAX_DISTORTION_RATIO = 2.0  # corner: undistorted / distorted distance from the principal point


def intrinsics_problem(cam: Camera) -> str | None:
    """What is wrong with a camera's intrinsics, as '<problem>: <likely fix>', or None.

    Checks (all vectorised over a few hundred sample rays): finite parameters,
    positive focal lengths that give a field of view below MAX_FOV_DEG (a focal
    length in millimetres instead of pixels fails this), the principal point
    inside the image or within PRINCIPAL_POINT_MARGIN of it, and a distortion
    that maps the ray bundle onto the whole image monotonically (no fold-over
    before the image corners) without moving a corner by more than a factor
    MAX_DISTORTION_RATIO.
    """
    p = np.asarray(cam.params, dtype=np.float64)
    info = cam._colmap.params_info
    if not np.isfinite(p).all():
        return f"parameters ({info}) hold NaN or infinity: {p.tolist()}"
    fx, fy = cam.focal
    cx, cy = cam.principal_point
    W, H = cam.width, cam.height
    if W <= 0 or H <= 0:
        return f"image size {W}x{H} is not positive"
    if fx <= 0 or fy <= 0:
        return (
            f"focal length ({fx:g}, {fy:g}) px is not positive: COLMAP's focal lengths are "
            "positive pixels (check the sign and the parameter order " + info + ")"
        )
    m = PRINCIPAL_POINT_MARGIN
    if not (-m * W <= cx <= (1 + m) * W and -m * H <= cy <= (1 + m) * H):
        return (
            f"principal point ({cx:g}, {cy:g}) px lies outside the {W}x{H} image: it is in pixels "
            f"(about ({W / 2:g}, {H / 2:g}) for a centred lens), not normalised, and the image size "
            "must be the frames' size"
        )
    if cam.model in FISHEYE_MODELS:
        return None
    fov = float(np.degrees(2 * np.arctan(W / (2 * fx))))
    if fov > MAX_FOV_DEG:
        return (
            f"focal length {fx:g} px gives a field of view of {fov:.0f} degrees across {W} px: "
            f"focal lengths are in pixels (a focal length in mm times the sensor's pixels per mm)"
        )
    if cam.is_undistorted:
        return None
    # The rays towards the four corners: distort along each and require the distorted
    # distance to grow monotonically until it reaches the corner.
    corners = np.array([[0.0, 0.0], [W, 0.0], [0.0, H], [W, H]]) - [cx, cy]
    r_corner = np.linalg.norm(corners, axis=1)  # (4,) px
    dirs = corners / np.maximum(r_corner, 1e-9)[:, None]
    s = np.linspace(0.0, MAX_DISTORTION_RATIO, 400)[1:]  # radius / corner radius
    pix = s[None, :, None] * r_corner[:, None, None] * dirs[:, None, :]  # (4, S, 2) undistorted px
    xn = pix / [fx, fy]
    pts = np.concatenate([xn.reshape(-1, 2), np.ones((xn.size // 2, 1))], axis=1)
    uv = np.asarray(cam._colmap.img_from_cam(pts, check_cheirality=False), dtype=np.float64)
    rd = np.linalg.norm(uv.reshape(4, len(s), 2) - [cx, cy], axis=2) / r_corner[:, None]  # (4, S)
    rd = np.where(np.isfinite(rd), rd, -np.inf)
    reached = rd >= 1.0
    n_pin = 3 if cam.model.startswith("SIMPLE") or cam.model == "RADIAL" else 4
    k_info = ", ".join(f"{v:g}" for v in p[n_pin:])
    fold = (
        f"distortion ({k_info}) folds the image over or does not reach its corners within a "
        f"factor {MAX_DISTORTION_RATIO:g}: the coefficients are out of any lens's range (wrong sign "
        f"or order? {info}); a fisheye lens needs a fisheye model such as OPENCV_FISHEYE"
    )
    for k in range(4):  # the 4 corners
        if not reached[k].any():
            return fold
        first = int(np.argmax(reached[k]))
        if np.any(np.diff(np.concatenate([[0.0], rd[k, : first + 1]])) <= 0):
            return fold
        if s[first] < 1.0 / MAX_DISTORTION_RATIO:
            return (
                f"distortion moves the image corners by more than a factor {MAX_DISTORTION_RATIO:g} "
                f"(wrong sign or order of the coefficients? {info})"
            )
    return None
