"""Sequence datasets (DATASET.md, format 1): a lazy, validating reader and a writer.

Reading never writes into the dataset folder. Frames are read on demand; opening
a dataset reads sequence.yaml, the calibration and the folder listings, and
checks every frame's size from its file header (no decoding).

    ds = Dataset("datasets/walk")
    ds.cameras["cam00"].project(points)
    img = ds.frame("cam00", 12)            # (H, W, 3) uint8 RGB

The writer builds a dataset in a temporary folder beside the target and moves it
into place only when everything is written, so a failed run leaves nothing that
looks like a dataset:

    with DatasetWriter("datasets/walk", cameras, fps=25, frames=40, subject="...") as w:
        w.write_scan(V, F); w.write_frame("cam00", 0, img); ...
"""

from __future__ import annotations

import difflib
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from meshtrack.data.atomic import atomic_dir, write_image, write_mask
from meshtrack.data.cameras import Camera, intrinsics_problem
from meshtrack.errors import DatasetError

FORMAT_VERSION = 1
FRAME_RE = re.compile(r"^(\d{6})\.(png|jpg|jpeg)$", re.IGNORECASE)
IMAGE_EXTS = (".png", ".jpg", ".jpeg")


CAMERA_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")  # as the workflow's {cam} wildcard
# PNG colour types: channels, colour, alpha
_PNG_COLOUR = {0: (1, False, False), 2: (3, True, False), 3: (3, True, False), 4: (2, False, True), 6: (4, True, True)}


# ------------------------------------------------------------------ image headers
@dataclass(frozen=True)
class ImageHeader:
    """What a PNG or JPEG header says: size, bits per sample, colour or grey, alpha."""

    width: int
    height: int
    bits: int
    colour: bool
    alpha: bool
    kind: str  # "png" | "jpeg"

    def describe(self) -> str:
        return (
            f"{self.bits}-bit {'colour' if self.colour else 'greyscale'}"
            f"{' with alpha' if self.alpha else ''} {self.kind.upper()}"
        )


def _open_image(path: Path):
    try:
        return open(path, "rb")
    except FileNotFoundError:  # gone since the dataset was listed (or never listed: check_frames off)
        raise DatasetError(path, "is missing") from None
    except OSError as exc:  # permission, a folder named like a frame, ...
        raise DatasetError(path, f"cannot be opened ({exc.strerror or exc}): check its permissions") from None


def image_header(path: Path) -> ImageHeader:
    """The header of a PNG or JPEG (:class:`ImageHeader`), without decoding."""
    with _open_image(path) as f:
        head = f.read(32)
        if head.startswith(b"\x89PNG\r\n\x1a\n") and head[12:16] == b"IHDR" and len(head) >= 26:
            w, h = struct.unpack(">II", head[16:24])
            bits, ctype = head[24], head[25]
            if ctype not in _PNG_COLOUR:
                raise DatasetError(path, f"PNG colour type {ctype} is not a valid PNG")
            _, colour, alpha = _PNG_COLOUR[ctype]
            return ImageHeader(int(w), int(h), 8 if ctype == 3 else int(bits), colour, alpha, "png")
        if head.startswith(b"\xff\xd8"):
            f.seek(2)
            while True:
                marker = f.read(2)
                if len(marker) < 2 or marker[0] != 0xFF:
                    break
                code = marker[1]
                if code in (0xD8, 0x01) or 0xD0 <= code <= 0xD7:
                    continue
                seg = f.read(2)
                if len(seg) < 2:
                    break
                length = struct.unpack(">H", seg)[0]
                if 0xC0 <= code <= 0xCF and code not in (0xC4, 0xC8, 0xCC):
                    data = f.read(6)
                    if len(data) < 6:
                        break
                    h, w = struct.unpack(">HH", data[1:5])
                    return ImageHeader(int(w), int(h), int(data[0]), data[5] >= 3, False, "jpeg")
                f.seek(length - 2, 1)
    raise DatasetError(path, "not a readable PNG or JPEG image")


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG or JPEG from its header, without decoding."""
    h = image_header(path)
    return h.width, h.height


def read_rgb(path: Path) -> np.ndarray:
    """Decode an 8-bit image as (H, W, 3) uint8 RGB; DatasetError if unreadable."""
    import cv2

    _open_image(path).close()  # an unreadable file is named as such, not as corrupt
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)  # grey -> 3 equal channels; 16-bit -> top 8 bits
    if img is None:
        raise DatasetError(path, "cannot be decoded as an image (corrupt or not PNG/JPEG)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def check_high_bits(path: Path) -> None:
    """A 16-bit image must use the high bits: 12-bit (or 10-bit) data stored in 16-bit PNGs
    reads as almost black (the reader keeps the top 8 bits). Decodes the file."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetError(path, "cannot be decoded as an image (corrupt or not PNG/JPEG)")
    if img.dtype == np.uint16 and int(img.max()) < 4096:
        raise DatasetError(
            path,
            f"16-bit image whose values stay below 4096 (max {int(img.max())}): "
            "12-bit data in a 16-bit PNG reads as black; scale it to the full "
            "16-bit range (x16) or store 8-bit frames",
        )


def read_mask(path: Path) -> np.ndarray:
    """Decode a silhouette PNG as (H, W) bool (non-zero is subject)."""
    import cv2

    _open_image(path).close()
    m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if m is None:
        raise DatasetError(path, "cannot be decoded as a silhouette image")
    if m.ndim == 3:
        m = m[..., 0]
    return m > 127


def silhouette_reader(folder: str | Path, cameras: dict) -> Callable[[str, int], np.ndarray]:
    """silhouette(camera, t) -> (H, W) bool from ``folder/<camera>/<frame>.png`` (the
    silhouettes stage's layout), checked against the camera's image size: a missing or
    wrongly sized mask is a DatasetError naming the file. ``cameras``: name -> Camera."""
    folder = Path(folder)

    def silhouette(cam: str, t: int) -> np.ndarray:
        p = folder / cam / f"{t:06d}.png"
        if not p.is_file():
            raise DatasetError(p, "silhouette is missing")
        m = read_mask(p)
        c = cameras[cam]
        if m.shape != (c.height, c.width):
            raise DatasetError(p, f"silhouette is {m.shape[1]}x{m.shape[0]} but camera {cam} is {c.width}x{c.height}")
        return m

    return silhouette


# ------------------------------------------------------------------ sequence.yaml
@dataclass
class SequenceInfo:
    fps: float
    frames: int
    cameras: list[str]
    units: str = "m"
    subject: str = ""
    format: int = FORMAT_VERSION

    @classmethod
    def read(cls, path: Path) -> SequenceInfo:
        if not path.is_file():
            raise DatasetError(path, "sequence.yaml is missing: this is not a dataset folder (DATASET.md)")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
            what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise DatasetError(path, f"is not valid YAML{where} ({what}): DATASET.md shows the expected keys") from None
        if not isinstance(data, dict):
            raise DatasetError(path, "must be a YAML mapping with format, fps, frames, cameras")
        missing = [k for k in ("format", "fps", "frames", "cameras") if k not in data]
        if missing:
            raise DatasetError(path, f"lacks required key(s): {', '.join(missing)}")
        if data["format"] != FORMAT_VERSION:
            raise DatasetError(
                path, f"unknown format version {data['format']!r}; this meshtrack reads format {FORMAT_VERSION}"
            )
        frames = data["frames"]
        if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
            raise DatasetError(path, f"frames must be a positive integer, got {frames!r}")
        cams = data["cameras"]
        if not isinstance(cams, list) or not cams or not all(isinstance(c, str) and c for c in cams):
            raise DatasetError(path, "cameras must be a non-empty list of camera names")
        if len(set(cams)) != len(cams):
            raise DatasetError(path, "cameras lists a camera twice")
        bad = [c for c in cams if not CAMERA_NAME_RE.match(c)]
        if bad:
            raise DatasetError(
                path,
                f"camera name {bad[0]!r} is not a plain folder name: use letters, "
                "digits, '_', '.' and '-' (starting with a letter or digit), as "
                "the frames/<camera>/ folders and the COLMAP image names",
            )
        fps = data["fps"]
        if not isinstance(fps, (int, float)) or isinstance(fps, bool) or fps <= 0:
            raise DatasetError(path, f"fps must be a positive number, got {fps!r}")
        units = data.get("units", "m")
        if units != "m":
            raise DatasetError(
                path, f"units must be 'm' (metres), got {units!r}: convert the scan and calibration to metres"
            )
        return cls(
            fps=float(fps),
            frames=frames,
            cameras=list(cams),
            units=units,
            subject=str(data.get("subject", "")),
            format=data["format"],
        )

    def to_yaml(self) -> str:
        return yaml.safe_dump(
            {
                "format": self.format,
                "fps": self.fps,
                "frames": self.frames,
                "cameras": self.cameras,
                "units": self.units,
                "subject": self.subject,
            },
            sort_keys=False,
        )


# ------------------------------------------------------------------ calibration
def _check_cameras_txt(path: Path) -> None:
    """Each line of a COLMAP cameras.txt names a known model and gives its parameter count
    (pycolmap's own message for either is an internal check failure)."""
    import pycolmap

    models = [m for m in pycolmap.CameraModelId.__members__ if m != "INVALID"]
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        where = f"line {n} (camera id {parts[0]})"
        if len(parts) < 4:
            raise DatasetError(path, f"{where}: needs CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]")
        if parts[1] not in models:
            close = difflib.get_close_matches(parts[1].upper(), models, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise DatasetError(
                path, f"{where}: unknown camera model {parts[1]!r}{hint}; COLMAP's models: {', '.join(models)}"
            )
        try:
            w, h = int(parts[2]), int(parts[3])
            [float(x) for x in parts[4:]]
        except ValueError:
            raise DatasetError(path, f"{where}: width, height and parameters must be numbers") from None
        want = pycolmap.Camera.create_from_model_name(1, parts[1], 1.0, max(w, 1), max(h, 1))
        if len(parts) - 4 != len(want.params):
            raise DatasetError(
                path,
                f"{where}: model {parts[1]} takes {len(want.params)} parameters "
                f"({want.params_info}), the line gives {len(parts) - 4}",
            )


def model_camera_names(folder: Path) -> list[str]:
    """The camera names (first path component of each image name) of the COLMAP model in
    ``folder``, in image-id order, without checking the cameras (read_calibration does)."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    try:
        rec.read_text(str(folder)) if (folder / "images.txt").is_file() else rec.read_binary(str(folder))
    except Exception as exc:
        raise DatasetError(folder, f"the COLMAP model cannot be read ({exc})") from exc
    return list(dict.fromkeys(image.name.replace("\\", "/").split("/")[0] for _, image in sorted(rec.images.items())))


def read_calibration(folder: Path, names: list[str] | None = None) -> dict[str, Camera]:
    """Cameras ``names`` from the COLMAP model (text or binary) in ``folder``.

    ``names=None`` reads every camera of the model, in COLMAP image-id order.
    """
    import pycolmap

    if not folder.is_dir():
        raise DatasetError(folder, "calibration folder is missing (a COLMAP model is required)")
    has_text = (folder / "cameras.txt").is_file() and (folder / "images.txt").is_file()
    has_bin = (folder / "cameras.bin").is_file() and (folder / "images.bin").is_file()
    if not (has_text or has_bin):
        raise DatasetError(
            folder, "holds no COLMAP model: need cameras.txt and images.txt (or cameras.bin and images.bin)"
        )
    if has_text:
        _check_cameras_txt(folder / "cameras.txt")
    try:
        rec = pycolmap.Reconstruction()
        rec.read_text(str(folder)) if has_text else rec.read_binary(str(folder))
    except Exception as exc:
        raise DatasetError(folder, f"the COLMAP model cannot be read ({exc})") from exc
    by_name: dict[str, list] = {}
    for image in rec.images.values():
        by_name.setdefault(image.name.replace("\\", "/").split("/")[0], []).append(image)
    if names is None:
        names = list(
            dict.fromkeys(image.name.replace("\\", "/").split("/")[0] for _, image in sorted(rec.images.items()))
        )
    cams = {}
    for name in names:
        imgs = by_name.get(name, [])
        if not imgs:
            raise DatasetError(
                folder,
                f"camera {name!r} is listed in sequence.yaml but has no image "
                f"in the COLMAP model (images there: {sorted(by_name)})",
            )
        if len(imgs) > 1:
            raise DatasetError(
                folder,
                f"camera {name!r} has {len(imgs)} images in the COLMAP model; "
                "exactly one registered image per camera is expected",
            )
        image = imgs[0]
        if not image.has_pose:
            raise DatasetError(folder, f"camera {name!r}: its COLMAP image is not registered (no pose)")
        try:
            cam = Camera.from_colmap(name, rec.cameras[image.camera_id], image)
        except ValueError as exc:
            raise DatasetError(folder, str(exc)) from None
        problem = intrinsics_problem(cam)
        if problem:
            raise DatasetError(
                folder / ("cameras.txt" if has_text else "cameras.bin"),
                f"camera {name!r} (COLMAP camera {image.camera_id}, {cam.model}): {problem}",
            )
        cams[name] = cam
    return cams


def write_calibration(folder: Path, cameras: dict[str, Camera], binary: bool = False) -> None:
    """Write cameras as a COLMAP model (one camera and one image per camera)."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    for i, (name, cam) in enumerate(cameras.items(), start=1):
        pc, pose = cam.to_colmap(camera_id=i)
        rec.add_camera_with_trivial_rig(pc)
        rec.add_image_with_trivial_frame(pycolmap.Image(name=name, camera_id=i, image_id=i), pose)
    folder.mkdir(parents=True, exist_ok=True)
    rec.write_binary(str(folder)) if binary else rec.write_text(str(folder))


# ------------------------------------------------------------------ the reader
class Dataset:
    """A dataset folder, opened read-only and validated (see module docstring).

    ``info`` is the SequenceInfo, ``cameras`` maps camera names (in
    sequence.yaml's order) to :class:`~meshtrack.data.cameras.Camera`.
    """

    def __init__(self, root: str | Path, check_frames: bool = True):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(self.root, "dataset folder does not exist")
        self.info = SequenceInfo.read(self.root / "sequence.yaml")
        self.cameras = read_calibration(self.root / "calibration", self.info.cameras)
        self._frame_ext = {}
        self._check_frame_folders(check_frames)
        self._check_backgrounds()
        if self.has_silhouettes:
            self._check_mask_folders(self.root / "silhouettes")

    # -------------------------------------------------------------- listings
    @property
    def camera_names(self) -> list[str]:
        return list(self.info.cameras)

    @property
    def num_frames(self) -> int:
        return self.info.frames

    def _listing(self, folder: Path) -> dict[int, Path]:
        out = {}
        for p in folder.iterdir():
            m = FRAME_RE.match(p.name)
            if m:
                out[int(m.group(1))] = p
        return out

    def _check_listing(self, folder: Path, what: str) -> dict[int, Path]:
        if not folder.is_dir():
            raise DatasetError(folder, f"{what} folder is missing")
        files = self._listing(folder)
        n = self.num_frames
        missing = [t for t in range(n) if t not in files]
        extra = sorted(t for t in files if t >= n)
        if missing and len(missing) == n:
            raise DatasetError(folder, f"holds no {what} named 000000.png ...")
        if missing:
            raise DatasetError(
                folder / f"{missing[0]:06d}.png", f"{what} is missing ({len(missing)} of {n} missing in {folder})"
            )
        if extra:
            raise DatasetError(
                folder,
                f"frames count mismatch: sequence.yaml says {n} frames but "
                f"{folder} holds {n + len(extra)} (up to {max(extra):06d})",
            )
        return files

    def _check_size(self, path: Path, cam: Camera, what: str) -> ImageHeader:
        head = image_header(path)
        if (head.width, head.height) != (cam.width, cam.height):
            raise DatasetError(
                path,
                f"{what} is {head.width}x{head.height} but camera {cam.name} is calibrated at {cam.width}x{cam.height}",
            )
        return head

    def _check_frame_folders(self, check_sizes: bool) -> None:
        """Every frame's header: the camera's size, and stored like the camera's first frame
        (bit depth, colour or grey, alpha), so that every frame of a camera reads alike."""
        self.frame_header: dict[str, ImageHeader] = {}
        for name, cam in self.cameras.items():
            files = self._check_listing(self.root / "frames" / name, "frame")
            exts = {p.suffix.lower() for p in files.values()}
            if len(exts) > 1:
                raise DatasetError(self.root / "frames" / name, f"mixes image types {sorted(exts)}")
            self._frame_ext[name] = files[0].suffix
            first = self._check_size(files[0], cam, "frame")
            self.frame_header[name] = first
            for t in range(1, self.num_frames) if check_sizes else ():
                head = self._check_size(files[t], cam, "frame")
                if (head.bits, head.colour, head.alpha) != (first.bits, first.colour, first.alpha):
                    raise DatasetError(
                        files[t],
                        f"is stored as {head.describe()} but {files[0].name} of camera "
                        f"{name} as {first.describe()}: store every frame of "
                        "a camera alike",
                    )

    def _check_mask_folders(self, base: Path) -> None:
        """Every shipped mask: a PNG (silhouette() reads <frame>.png) of the camera's size."""
        for name, cam in self.cameras.items():
            files = self._check_listing(base / name, "silhouette")
            for t in range(self.num_frames):
                if files[t].suffix.lower() != ".png":
                    raise DatasetError(
                        files[t],
                        "silhouette must be a PNG (DATASET.md: 8-bit, 0 "
                        "background, 255 subject); JPEG blurs the mask's edges",
                    )
                self._check_size(files[t], cam, "silhouette")

    def _check_backgrounds(self) -> None:
        if self.has_silhouettes and not (self.root / "background").is_dir():
            return
        for name, cam in self.cameras.items():
            p = self.background_path(name)
            if p is None:
                raise DatasetError(
                    self.root / "background" / f"{name}.png",
                    "background plate is missing (required unless silhouettes/ is given)",
                )
            head = self._check_size(p, cam, "background plate")
            frames = self.frame_header[name]
            if head.colour != frames.colour:
                raise DatasetError(
                    p,
                    f"background plate is {'colour' if head.colour else 'greyscale'} "
                    f"but the frames of camera {name} are "
                    f"{'colour' if frames.colour else 'greyscale'}: the silhouettes "
                    "compare frames with the plate; store both in colour (or both grey)",
                )

    # -------------------------------------------------------------- paths and data
    def frame_path(self, camera: str, t: int) -> Path:
        return self.root / "frames" / camera / f"{t:06d}{self._frame_ext[camera]}"

    def frame(self, camera: str, t: int) -> np.ndarray:
        """Frame t of ``camera`` as (H, W, 3) uint8 RGB, read now."""
        if not 0 <= t < self.num_frames:
            raise IndexError(f"frame {t} out of range 0..{self.num_frames - 1}")
        img = read_rgb(self.frame_path(camera, t))
        cam = self.cameras[camera]
        if img.shape[:2] != (cam.height, cam.width):
            raise DatasetError(
                self.frame_path(camera, t), f"is {img.shape[1]}x{img.shape[0]}, expected {cam.width}x{cam.height}"
            )
        return img

    def background_path(self, camera: str) -> Path | None:
        for ext in IMAGE_EXTS:
            p = self.root / "background" / f"{camera}{ext}"
            if p.is_file():
                return p
        return None

    def background(self, camera: str) -> np.ndarray | None:
        p = self.background_path(camera)
        return None if p is None else read_rgb(p)

    @property
    def has_silhouettes(self) -> bool:
        return (self.root / "silhouettes").is_dir()

    def silhouette(self, camera: str, t: int) -> np.ndarray:
        """The dataset's own silhouette (H, W) bool; DatasetError if none shipped."""
        return read_mask(self.root / "silhouettes" / camera / f"{t:06d}.png")

    @cached_property
    def scan(self) -> tuple[np.ndarray, np.ndarray]:
        """The template mesh: vertices (V, 3) float64, faces (T, 3) int32."""
        from meshtrack.data.mesh import read_mesh

        return read_mesh(self.root / "scan.ply")

    # -------------------------------------------------------------- ground truth
    @property
    def has_ground_truth(self) -> bool:
        return (self.root / "ground_truth" / "vertices.npy").is_file()

    @cached_property
    def gt_vertices(self) -> np.ndarray:
        """Ground-truth vertex positions (F, V, 3) float32, memory-mapped."""
        p = self.root / "ground_truth" / "vertices.npy"
        if not p.is_file():
            raise DatasetError(p, "ground truth is missing (only synthetic datasets have it)")
        arr = np.load(p, mmap_mode="r")
        V = len(self.scan[0])
        if arr.ndim != 3 or arr.shape != (self.num_frames, V, 3):
            raise DatasetError(p, f"has shape {arr.shape}, expected ({self.num_frames}, {V}, 3)")
        return arr

    @cached_property
    def gt_frames(self) -> GroundTruthFrames:
        """Ground-truth vertex positions read frame by frame (``gt_frames[t]`` -> (V, 3)
        float32), never mapped: reading a whole sequence keeps one frame in memory, where
        the pages of the memory-mapped :attr:`gt_vertices` stay resident once touched."""
        arr = self.gt_vertices  # checks the shape
        return GroundTruthFrames(
            self.root / "ground_truth" / "vertices.npy", arr.shape, arr.dtype, arr.offset, arr.flags.c_contiguous
        )

    def gt_flow(self, camera: str, t: int) -> np.ndarray:
        from meshtrack.data.flow_exr import read_flow

        return read_flow(self.root / "ground_truth" / "flow" / camera / f"{t:06d}.exr")

    def gt_silhouette(self, camera: str, t: int) -> np.ndarray:
        return read_mask(self.root / "ground_truth" / "silhouettes" / camera / f"{t:06d}.png")

    # -------------------------------------------------------------- full check
    def validate_all(self) -> None:
        """Decode every frame, plate and shipped mask, and read the scan: slow, thorough.

        16-bit frames and plates must use the high bits (:func:`check_high_bits`); a
        shipped mask must hold its subject as values above 127 (0/1 masks read as empty).
        """
        _ = self.scan
        for name in self.camera_names:
            sixteen = self.frame_header[name].bits == 16
            for t in range(self.num_frames):
                self.frame(name, t)
                if sixteen:
                    check_high_bits(self.frame_path(name, t))
            bg = self.background_path(name)
            if bg is not None:
                self.background(name)
                if image_header(bg).bits == 16:
                    check_high_bits(bg)
            if self.has_silhouettes:
                for t in range(self.num_frames):
                    self._check_mask_values(self.root / "silhouettes" / name / f"{t:06d}.png")
        if self.has_ground_truth:
            _ = self.gt_vertices

    @staticmethod
    def _check_mask_values(path: Path) -> None:
        import cv2

        _open_image(path).close()
        m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if m is None:
            raise DatasetError(path, "cannot be decoded as a silhouette image")
        top = int(m.max())
        if 0 < top <= 127:
            raise DatasetError(
                path,
                f"silhouette values stay at or below {top}: masks are 0 = "
                "background, 255 = subject (a 0/1 mask reads as empty; scale it by 255)",
            )


class GroundTruthFrames:
    """The frames of a ground_truth/vertices.npy (F, V, 3), read one at a time from the file.

    ``shape`` and ``len`` as the array's; ``frames[t]`` reads frame t (V, 3);
    ``frames[:n]`` is the first n frames (also read lazily); ``np.asarray(frames)``
    reads them all.
    """

    def __init__(self, path: Path, shape: tuple, dtype, offset: int, c_order: bool = True, frames: int | None = None):
        if not c_order:
            raise DatasetError(path, "is stored in Fortran order; save it C-ordered (np.save of a C array)")
        self.path, self.dtype, self.offset = Path(path), np.dtype(dtype), int(offset)
        self._full = tuple(shape)
        self.shape = (self._full[0] if frames is None else int(frames),) + self._full[1:]

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, t):
        if isinstance(t, slice):
            start, stop, step = t.indices(len(self))
            if start != 0 or step != 1:
                raise IndexError("ground-truth frames slice only as [:n]")
            return GroundTruthFrames(self.path, self._full, self.dtype, self.offset, True, stop)
        t = int(t)
        if t < 0:
            t += len(self)
        if not 0 <= t < len(self):
            raise IndexError(f"frame {t} out of range 0..{len(self) - 1}")
        count = int(np.prod(self._full[1:]))
        with open(self.path, "rb") as f:
            f.seek(self.offset + t * count * self.dtype.itemsize)
            a = np.fromfile(f, dtype=self.dtype, count=count)
        if len(a) != count:
            raise DatasetError(self.path, f"ends inside frame {t}: the file is truncated")
        return a.reshape(self._full[1:])

    def __array__(self, dtype=None, copy=None):
        out = np.stack([self[t] for t in range(len(self))]) if len(self) else np.zeros(self.shape, self.dtype)
        return out if dtype is None else out.astype(dtype)


# ------------------------------------------------------------------ the writer
class DatasetWriter:
    """Write a dataset atomically; use as a context manager (see module docstring).

    On leaving the ``with`` block without error the dataset is checked for
    completeness (every frame, plate and the scan written) and moved to
    ``root``; on error the temporary folder is removed.
    """

    def __init__(
        self,
        root: str | Path,
        cameras: dict[str, Camera],
        *,
        fps: float,
        frames: int,
        subject: str = "",
        binary_calibration: bool = False,
        image_ext: str = ".png",
    ):
        self.root = Path(root)
        self.cameras = dict(cameras)
        self.info = SequenceInfo(fps=float(fps), frames=int(frames), cameras=list(cameras), subject=subject)
        self.binary_calibration = binary_calibration
        self.image_ext = image_ext
        self._ctx = None
        self.tmp: Path | None = None

    def __enter__(self) -> DatasetWriter:
        self._ctx = atomic_dir(self.root)
        self.tmp = self._ctx.__enter__()
        write_calibration(self.tmp / "calibration", self.cameras, binary=self.binary_calibration)
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                (self.tmp / "sequence.yaml").write_text(self.info.to_yaml())
                Dataset(self.tmp)  # complete and consistent, or raise before moving into place
            except BaseException as err:
                self._ctx.__exit__(type(err), err, err.__traceback__)
                raise
        return self._ctx.__exit__(exc_type, exc, tb)

    def _check(self, camera: str, t: int | None, image: np.ndarray) -> None:
        cam = self.cameras[camera]
        if image.shape[:2] != (cam.height, cam.width):
            raise ValueError(
                f"{camera}: image is {image.shape[1]}x{image.shape[0]}, camera is {cam.width}x{cam.height}"
            )
        if t is not None and not 0 <= t < self.info.frames:
            raise IndexError(f"frame {t} out of range")

    def write_scan(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        from meshtrack.data.mesh import write_ply

        write_ply(self.tmp / "scan.ply", vertices, faces)

    def write_frame(self, camera: str, t: int, image: np.ndarray) -> None:
        self._check(camera, t, image)
        write_image(self.tmp / "frames" / camera / f"{t:06d}{self.image_ext}", image)

    def write_background(self, camera: str, image: np.ndarray) -> None:
        self._check(camera, None, image)
        write_image(self.tmp / "background" / f"{camera}.png", image)

    def write_silhouette(self, camera: str, t: int, mask: np.ndarray) -> None:
        self._check(camera, t, mask)
        write_mask(self.tmp / "silhouettes" / camera / f"{t:06d}.png", mask)

    def write_gt_vertices(self, vertices: np.ndarray) -> None:
        arr = np.asarray(vertices, dtype=np.float32)
        if arr.ndim != 3 or arr.shape[0] != self.info.frames or arr.shape[2] != 3:
            raise ValueError(f"ground-truth vertices must be ({self.info.frames}, V, 3), got {arr.shape}")
        p = self.tmp / "ground_truth" / "vertices.npy"
        p.parent.mkdir(parents=True, exist_ok=True)
        np.save(p, arr)

    def write_gt_flow(self, camera: str, t: int, flow: np.ndarray) -> None:
        from meshtrack.data.flow_exr import write_flow

        self._check(camera, t, flow)
        write_flow(self.tmp / "ground_truth" / "flow" / camera / f"{t:06d}.exr", flow)

    def write_gt_silhouette(self, camera: str, t: int, mask: np.ndarray) -> None:
        self._check(camera, t, mask)
        write_mask(self.tmp / "ground_truth" / "silhouettes" / camera / f"{t:06d}.png", mask)
