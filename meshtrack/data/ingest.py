"""A real capture in: videos or image folders per camera plus another tool's calibration,
turned into a dataset folder (docs/DATASET.md).

The ``capture`` section of a sequence (config/schema.yaml, ``DEFAULTS`` here) names

- the frames: ``videos`` (a folder holding one video per camera, matched to the camera
  by name, or a mapping ``{camera: file}``) or ``images`` (a folder holding one image
  folder per camera, or ``{camera: folder}``; png/jpg, any file names, sorted naturally:
  ``img2`` before ``img10``);
- ``calibration: {file, format, units}``, read by :mod:`meshtrack.data.calibration_formats`;
- which ``cameras`` (default all of the calibration), ``frames: {start, stop, step}``, a
  per-camera ``offsets`` (frames; the camera's frame ``start + offset + k step`` becomes
  the sequence's frame k), a ``resize`` factor (the calibration scaled with the frames);
- clean ``plates`` (a folder of ``<camera>.png|jpg``) or, without them, plates estimated
  from the sequence (:func:`estimate_plate`);
- or ``masks`` from another tool (a folder holding one mask folder per camera, or ``{camera:
  folder}``; one mask per source frame, in natural order, any bit depth, alpha used when it
  varies), thresholded at ``mask_threshold`` of their full scale into the dataset's
  silhouettes/, which the silhouettes stage then takes (``silhouettes.source: auto``); without
  ``plates`` no plate is written or estimated;
- the ``scan`` (PLY, OBJ, GLB in ``scan_units``) or, without one, a template made from the
  visual hull of frame 0 (:func:`template_from_hull`; coarser than a scan).

:func:`plan` finds and checks everything (decoding every video to count its frames: a
container's frame count is only a guess) and fails with one line naming the camera, the
file and by how much when the cameras disagree with each other or with the calibration.
:func:`ingest` then writes the dataset atomically (meshtrack.data.dataset.DatasetWriter) with an
``ingest/`` folder: report.json, report.md and, for estimated plates, a confidence image per
camera. Nothing is written into the user's folders.

Videos are read with OpenCV's bundled FFmpeg (cv2.VideoCapture), which applies the
container's rotation metadata (CAP_PROP_ORIENTATION_AUTO): frames come out as a player
shows them, as the calibration tools (which read with OpenCV too) saw them. The rotation,
the container's frame rate and the spread of the frame timestamps are reported; frame
intervals further than VFR_TOL from 1/fps (variable frame rate) give a warning, not an error
(frames are taken in decoding order). For such a video OpenCV gives the average rate (an mp4
that skipped one frame in 17: 23.5 for 25 fps), so when the cameras' rates then disagree the
error says which video is variable-rate.

Command line (the same, and a summary printed)::

    python -m meshtrack.data.ingest FRAMES --calibration FILE --out DATASET_DIR [options]
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meshtrack.data.calibration_formats import UNITS, import_calibration, natural_key
from meshtrack.data.cameras import Camera
from meshtrack.errors import DatasetError, MeshtrackError
from meshtrack.workflow.config import deep_merge

log = logging.getLogger(__name__)

VIDEO_EXTS = (".mp4", ".mov", ".avi", ".mkv", ".m4v", ".webm")
IMAGE_EXTS = (".png", ".jpg", ".jpeg")
MASK_EXTS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
# Frame rates of two cameras agreeing to this fraction are the same rate (29.97 vs 30 is not).
FPS_TOL = 1e-3
# A frame interval further than this fraction from 1/fps marks variable frame rate.
VFR_TOL = 0.25
REPORT = "ingest/report.json"

DEFAULTS = {
    "videos": None,
    "images": None,
    "calibration": {"file": None, "format": "auto", "units": None, "check_units": True},
    "cameras": [],
    "frames": {"start": 0, "stop": None, "step": 1},
    "offsets": {},
    "resize": 1.0,
    "fps": None,
    "plates": None,
    "masks": None,
    "mask_threshold": 0.5,
    "mask_invert": False,
    "plate_estimate": {"method": "mode", "samples": 30, "tolerance": 12.0, "min_confidence": 0.5, "frames": "all"},
    "scan": None,
    "scan_units": "m",
    "template": {"faces": 5000},
    "subject": None,
}


def resolve(params: dict | None) -> dict:
    """``params`` over DEFAULTS, with the keys that must be given checked."""
    p = deep_merge(DEFAULTS, params or {})
    unknown = sorted(set(params or {}) - set(DEFAULTS))
    if unknown:
        raise MeshtrackError(f"capture: unknown key {unknown[0]!r} (keys: {', '.join(DEFAULTS)})")
    if (p["videos"] is None) == (p["images"] is None):
        raise MeshtrackError(
            "capture: give exactly one of videos (one video per camera) or images (one image folder per camera)"
        )
    if not p["calibration"].get("file"):
        raise MeshtrackError(
            "capture: calibration.file is required (the calibration of the cameras; docs/CAPTURE.md lists the formats)"
        )
    fr = p["frames"]
    if int(fr["step"]) < 1 or int(fr["start"]) < 0 or (fr["stop"] is not None and int(fr["stop"]) <= int(fr["start"])):
        raise MeshtrackError(f"capture.frames: need start >= 0, step >= 1 and stop > start, got {fr}")
    if not float(p["resize"]) > 0:
        raise MeshtrackError(f"capture.resize must be positive, got {p['resize']}")
    if p["plate_estimate"]["frames"] not in ("all", "sequence"):
        raise MeshtrackError(
            f"capture.plate_estimate.frames must be all or sequence, got {p['plate_estimate']['frames']!r}"
        )
    if not 0 < float(p["mask_threshold"]) < 1:
        raise MeshtrackError(
            f"capture.mask_threshold is a fraction of the masks' full scale, in (0, 1); got {p['mask_threshold']}"
        )
    if p["scan_units"] not in (*UNITS, "auto"):
        raise MeshtrackError(f"capture.scan_units must be one of {', '.join(UNITS)} or auto, got {p['scan_units']!r}")
    return p


# ------------------------------------------------------------------ frame sources
@dataclass
class Probe:
    """What one camera's frames are: size as decoded, frame rate, frames counted by decoding."""

    width: int
    height: int
    frames: int
    fps: float | None = None
    header_frames: int | None = None
    rotation: int = 0
    interval_ms: tuple[float, float] | None = None  # smallest and largest frame interval
    vfr: bool = False

    def to_dict(self) -> dict:
        return dict(self.__dict__.items())


class VideoSource:
    """One camera's video, decoded with OpenCV's FFmpeg, frames as RGB."""

    kind = "video"

    def __init__(self, camera: str, path: Path):
        self.camera, self.path = camera, Path(path)
        self._probe: Probe | None = None

    def _open(self):
        import cv2

        if not self.path.is_file():
            raise DatasetError(self.path, f"camera {self.camera}: video file is missing")
        cap = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            raise DatasetError(self.path, f"camera {self.camera}: OpenCV's FFmpeg cannot open this video")
        cap.set(cv2.CAP_PROP_ORIENTATION_AUTO, 1)
        return cap

    def probe(self) -> Probe:
        """Decode the whole video once (grab: no colour conversion) to count its frames."""
        import cv2

        if self._probe is not None:
            return self._probe
        cap = self._open()
        try:
            fps = float(cap.get(cv2.CAP_PROP_FPS))
            header = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            rotation = int(round(cap.get(cv2.CAP_PROP_ORIENTATION_META))) % 360
            ok, first = cap.read()
            if not ok:
                raise DatasetError(self.path, f"camera {self.camera}: no frame can be decoded")
            stamps = [cap.get(cv2.CAP_PROP_POS_MSEC)]
            n = 1
            while cap.grab():
                stamps.append(cap.get(cv2.CAP_PROP_POS_MSEC))
                n += 1
        finally:
            cap.release()
        d = np.diff(np.asarray(stamps, float))
        interval = (float(d.min()), float(d.max())) if len(d) else None
        vfr = bool(len(d) and fps > 0 and np.abs(d - 1000.0 / fps).max() > VFR_TOL * 1000.0 / fps)
        self._probe = Probe(
            width=int(first.shape[1]),
            height=int(first.shape[0]),
            frames=n,
            fps=fps if fps > 0 else None,
            header_frames=header,
            rotation=rotation,
            interval_ms=interval,
            vfr=vfr,
        )
        return self._probe

    def size(self) -> tuple[int, int]:
        """(w, h) of the first decoded frame (cheap)."""
        if self._probe is not None:
            return self._probe.width, self._probe.height
        cap = self._open()
        try:
            ok, first = cap.read()
        finally:
            cap.release()
        if not ok:
            raise DatasetError(self.path, f"camera {self.camera}: no frame can be decoded")
        return int(first.shape[1]), int(first.shape[0])

    def read(self, indices):
        """Yield (index, RGB frame) for the sorted ``indices``, decoding sequentially."""
        import cv2

        want = sorted({int(i) for i in indices})
        cap = self._open()
        try:
            i = 0
            for target in want:
                while i < target:
                    if not cap.grab():
                        raise DatasetError(
                            self.path, f"camera {self.camera}: the video ends at frame {i}, before frame {target}"
                        )
                    i += 1
                ok, frame = cap.read()
                if not ok:
                    raise DatasetError(self.path, f"camera {self.camera}: frame {target} cannot be decoded")
                i += 1
                yield target, cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        finally:
            cap.release()


def _folder_images(camera: str, path: Path, exts, folder: str, what: str) -> list[Path]:
    """The files of ``path`` whose suffix is in ``exts``, in natural order of their names; a
    missing folder or one holding none is a DatasetError naming the camera."""
    if not path.is_dir():
        raise DatasetError(path, f"camera {camera}: {folder} is missing")
    files = sorted(
        (p for p in path.iterdir() if p.suffix.lower() in exts and p.is_file()), key=lambda p: natural_key(p.name)
    )
    if not files:
        raise DatasetError(path, f"camera {camera}: holds no {what}")
    return files


class ImageSource:
    """One camera's folder of images (png/jpg), in natural order of their names."""

    kind = "images"

    def __init__(self, camera: str, path: Path):
        self.camera, self.path = camera, Path(path)
        self.files = _folder_images(camera, self.path, IMAGE_EXTS, "image folder", "png or jpg image")
        self._probe: Probe | None = None

    def size(self) -> tuple[int, int]:
        from meshtrack.data.dataset import image_size

        return image_size(self.files[0])

    def probe(self) -> Probe:
        """Every image's size from its header (they must agree); decoding happens in read()."""
        from meshtrack.data.dataset import image_size

        if self._probe is None:
            w, h = self.size()
            for p in self.files[1:]:
                if image_size(p) != (w, h):
                    ww, hh = image_size(p)
                    raise DatasetError(
                        p,
                        f"camera {self.camera}: image is {ww}x{hh}, the folder's first "
                        f"image {self.files[0].name} is {w}x{h}",
                    )
            self._probe = Probe(width=w, height=h, frames=len(self.files))
        return self._probe

    def read(self, indices):
        from meshtrack.data.dataset import read_rgb

        for i in sorted({int(i) for i in indices}):
            yield i, read_rgb(self.files[i])


class MaskSource:
    """One camera's masks from another tool: a folder of one image per source frame, in natural
    order of their names (png, jpg, tif, bmp, webp; 8- or 16-bit or float; grey, colour or with
    alpha). :meth:`read` turns them into subject masks (docs/CAPTURE.md, "Masks")."""

    kind = "masks"

    def __init__(self, camera: str, path: Path):
        self.camera, self.path = camera, Path(path)
        self.files = _folder_images(camera, self.path, MASK_EXTS, "mask folder", f"mask image ({', '.join(MASK_EXTS)})")
        self.scale: float | None = None  # the masks' full scale, fixed by the first mask holding a subject
        self.first: Path | None = None
        self.alpha = False

    def check(self, probe: Probe, source) -> None:
        """One mask per source frame, each of the frames' size (from the PNG/JPEG headers)."""
        from meshtrack.data.dataset import image_size

        if len(self.files) != probe.frames:
            raise DatasetError(
                self.path,
                f"camera {self.camera}: {len(self.files)} masks, but its "
                f"{'video' if source.kind == 'video' else 'image folder'} "
                f"{source.path} has {probe.frames} frames "
                f"({len(self.files) - probe.frames:+d}); give one mask per frame",
            )
        for q in self.files:
            if q.suffix.lower() in IMAGE_EXTS:
                self._check_size(q, image_size(q), probe)

    def _check_size(self, q: Path, wh: tuple[int, int], probe: Probe) -> None:
        if tuple(wh) != (probe.width, probe.height):
            raise DatasetError(
                q,
                f"camera {self.camera}: the mask is {wh[0]}x{wh[1]} but the camera's frames are "
                f"{probe.width}x{probe.height} ({wh[0] - probe.width:+d} px wide, "
                f"{wh[1] - probe.height:+d} px high)",
            )

    def _fraction(self, q: Path, m: np.ndarray) -> np.ndarray:
        """A decoded mask as the subject's fraction of full scale, (H, W) float32 in [0, 1]."""
        if m.ndim == 3:
            if m.shape[2] in (2, 4) and m[..., -1].min() != m[..., -1].max():
                m, self.alpha = m[..., -1], True  # a cut-out or matte: the alpha channel is the mask
            else:
                m = m[..., :3].max(axis=-1) if m.shape[2] >= 3 else m[..., 0]  # any channel marks subject
        top = float(m.max())
        if np.issubdtype(m.dtype, np.floating):
            if top > 1:
                raise DatasetError(
                    q, f"camera {self.camera}: a floating-point mask must lie in 0-1, this one reaches {top:g}"
                )
            return m.astype(np.float32)
        if self.scale is None and top > 0:  # the first mask holding a subject fixes the camera's scale
            self.scale = 1.0 if top == 1 else float(np.iinfo(m.dtype).max)  # 0/1 masks, else the bit depth's
            self.first = q
        full = self.scale or float(np.iinfo(m.dtype).max)
        if top > full:
            raise DatasetError(
                q,
                f"camera {self.camera}: mask values reach {top:g}, but {self.first.name} holds "
                f"0/1 masks; store every mask of a camera alike",
            )
        return m.astype(np.float32) / np.float32(full)

    def read(self, indices, probe: Probe, size: tuple[int, int], threshold: float, invert: bool):
        """Yield (index, (H, W) bool mask at ``size``) for the sorted source ``indices``: subject where
        the mask exceeds ``threshold`` of its full scale (``invert``: where it does not). Resizing
        averages the fractions (INTER_AREA) before the threshold."""
        import cv2

        for i in sorted({int(i) for i in indices}):
            q = self.files[i]
            m = cv2.imread(str(q), cv2.IMREAD_UNCHANGED)
            if m is None:
                raise DatasetError(q, f"camera {self.camera}: cannot be decoded as a mask image")
            self._check_size(q, (m.shape[1], m.shape[0]), probe)
            subject = _resize(self._fraction(q, m), size) > threshold
            yield i, ~subject if invert else subject


def _stem_match(names: list[str], entries: dict[str, Path], where: Path, what: str) -> dict[str, Path]:
    """Entries (file stem -> path) matched to camera names: the stem equal to the name, else the
    one stem ending in the name after a separator (``take1_cam00`` for ``cam00``)."""
    out, used = {}, {}
    for name in names:
        hit = [s for s in entries if s == name] or [
            s for s in entries if s.endswith(name) and not s[-len(name) - 1].isalnum()
        ]
        if len(hit) > 1:
            raise DatasetError(
                where,
                f"camera {name}: {len(hit)} {what}s match its name "
                f"({', '.join(entries[s].name for s in hit)}); give capture.videos/"
                "images as a mapping {camera: path}",
            )
        if hit:
            if hit[0] in used:
                raise DatasetError(entries[hit[0]], f"matches both camera {used[hit[0]]} and camera {name}")
            used[hit[0]] = name
            out[name] = entries[hit[0]]
    return out


def _entries(folder: Path, kind: str) -> tuple[Path, dict[str, Path]]:
    """A capture folder's videos (by file stem) or image or mask folders (by name)."""
    if not folder.is_dir():
        raise DatasetError(folder, f"capture.{kind}: folder does not exist")
    if kind == "videos":
        return folder, {q.stem: q for q in folder.iterdir() if q.is_file() and q.suffix.lower() in VIDEO_EXTS}
    return folder, {q.name: q for q in folder.iterdir() if q.is_dir() and not q.name.startswith(".")}


_SOURCES = {
    "videos": ("video", VideoSource),
    "images": ("image folder", ImageSource),
    "masks": ("mask folder", MaskSource),
}


def _sources(p: dict, calibrated: list[str], selected: list[str], calib_path: Path, kind: str | None = None) -> dict:
    """camera -> VideoSource | ImageSource (the frames) or MaskSource (``kind="masks"``) for the
    selected cameras, or a clear error."""
    kind = kind or ("videos" if p["videos"] is not None else "images")
    spec = p[kind]
    what, Source = _SOURCES[kind]
    if isinstance(spec, dict):
        unknown = [c for c in spec if c not in calibrated]
        if unknown:
            raise DatasetError(
                Path(spec[unknown[0]]),
                f"capture.{kind} names camera {unknown[0]}, which the "
                f"calibration {calib_path} does not have (cameras: "
                f"{', '.join(calibrated)})",
            )
        missing = [c for c in selected if c not in spec]
        if missing:
            raise DatasetError(
                calib_path,
                f"camera {missing[0]} of the calibration has no {what} in "
                f"capture.{kind} (given: {', '.join(spec) or 'none'})",
            )
        return {c: Source(c, Path(spec[c])) for c in selected}
    folder, entries = _entries(Path(spec), kind)
    if not entries:
        raise DatasetError(
            folder,
            f"holds no {what} (capture.{kind}: "
            + (
                f"one video per camera, {', '.join(VIDEO_EXTS)})"
                if kind == "videos"
                else "one folder per camera, named after it)"
            ),
        )
    matched = _stem_match(calibrated, entries, folder, what)
    stray = sorted(set(entries.values()) - set(matched.values()), key=lambda q: natural_key(q.name))
    if stray:
        raise DatasetError(
            stray[0],
            f"this {what} matches no camera of the calibration {calib_path} "
            f"(cameras: {', '.join(calibrated)}); name it after its camera, move it "
            f"away, or give capture.{kind} as a mapping {{camera: path}}",
        )
    missing = [c for c in selected if c not in matched]
    if missing:
        raise DatasetError(
            folder,
            f"camera {missing[0]} of the calibration {calib_path} has no {what} here "
            f"(found: {', '.join(q.name for q in entries.values())})",
        )
    return {c: Source(c, matched[c]) for c in selected}


class _FrameSizes(dict):
    """An image_size lookup for calibration_formats: a camera's frame size, found on demand."""

    def __init__(self, sizer):
        super().__init__()
        self._sizer = sizer

    def get(self, name, default=None):
        try:
            return self._sizer(name)
        except MeshtrackError:
            return default


# ------------------------------------------------------------------ the plan
@dataclass
class Plan:
    """Everything ingest needs, checked: the source of every sequence frame of every camera."""

    params: dict
    calibration: Path
    cameras: dict[str, Camera]  # as calibrated (the source frames' size)
    out_cameras: dict[str, Camera]  # for the frames as written (resized)
    sources: dict
    probes: dict[str, Probe]
    indices: dict[str, list[int]]  # camera -> source frame of each sequence frame
    fps: float
    warnings: list[str] = field(default_factory=list)
    masks: dict = field(default_factory=dict)  # camera -> MaskSource, when capture.masks is given

    @property
    def frames(self) -> int:
        return len(next(iter(self.indices.values())))

    @property
    def names(self) -> list[str]:
        return list(self.cameras)


def _describe(src) -> str:
    return f"{src.camera} ({src.path})"


def _import(p: dict, sizer) -> tuple[Path, dict[str, Camera]]:
    c = p["calibration"]
    path = Path(c["file"])
    kw = dict(format=c.get("format", "auto"), units=c.get("units"), check_units=bool(c.get("check_units", True)))
    try:
        return path, import_calibration(path, **kw)
    except DatasetError as first:
        # a file without (whole) image sizes: take them from the frames
        try:
            return path, import_calibration(path, image_size=_FrameSizes(sizer), **kw)
        except DatasetError:
            raise first from None


def _frame_sizer(p: dict, kind: str, Source):
    """sizer(name): a camera's frame size, before the calibration's names are checked
    (MeshtrackError(name) when the capture has no source for that name)."""

    def sizer(name):
        spec = p[kind]
        if isinstance(spec, dict):
            if name not in spec:
                raise MeshtrackError(name)
            return Source(name, Path(spec[name])).size()
        folder, entries = _entries(Path(spec), kind)
        hit = _stem_match([name], entries, folder, kind)
        if name not in hit:
            raise MeshtrackError(name)
        return Source(name, hit[name]).size()

    return sizer


def _selected_cameras(p: dict, calib_path: Path, calibrated: dict) -> list[str]:
    """capture.cameras (default: every calibrated camera), each calibrated and listed once."""
    names = list(calibrated)
    selected = list(p["cameras"]) or names
    unknown = [c for c in selected if c not in calibrated]
    if unknown:
        raise DatasetError(
            calib_path,
            f"capture.cameras names camera {unknown[0]}, which this calibration "
            f"does not have (cameras: {', '.join(names)})",
        )
    if len(set(selected)) != len(selected):
        raise MeshtrackError(f"capture.cameras lists a camera twice: {selected}")
    return selected


def _check_probes(cams: dict, sources: dict, probes: dict, calib_path: Path, warnings: list[str]) -> None:
    """The frames' size against the calibration (DatasetError); warnings for rotation metadata,
    a variable frame rate and a header frame count that is not the decoded one."""
    for c, cam in cams.items():
        pr, src = probes[c], sources[c]
        if (pr.width, pr.height) != (cam.width, cam.height):
            dw, dh = cam.width - pr.width, cam.height - pr.height
            hint = ""
            if (pr.width, pr.height) == (cam.height, cam.width):
                hint = (
                    f"; the frames are the calibration's size turned by 90 degrees (the video's rotation "
                    f"metadata says {pr.rotation} degrees, applied when reading)"
                )
            raise DatasetError(
                src.path,
                f"camera {c}: the frames are {pr.width}x{pr.height} but the calibration "
                f"{calib_path} says {cam.width}x{cam.height} ({dw:+d} px wide, "
                f"{dh:+d} px high){hint}",
            )
        if pr.rotation:
            warnings.append(
                f"camera {c}: {src.path} carries rotation metadata of {pr.rotation} degrees; its "
                f"frames were rotated accordingly (as players and OpenCV show them)"
            )
        if pr.vfr:
            warnings.append(
                f"camera {c}: {src.path} has a variable frame rate (frame intervals "
                f"{pr.interval_ms[0]:.1f}-{pr.interval_ms[1]:.1f} ms at a nominal {pr.fps:g} fps); "
                "frames are taken in decoding order, so synchronisation may drift"
            )
        if pr.header_frames is not None and pr.header_frames != pr.frames:
            warnings.append(
                f"camera {c}: {src.path}'s header says {pr.header_frames} frames, "
                f"{pr.frames} decode (the decoded count is used)"
            )


def _frame_rate(p: dict, selected: list[str], sources: dict, probes: dict, warnings: list[str]) -> float:
    """The sequence's fps: the cameras' common rate (DatasetError when they differ), capture.fps
    when set, else 25 with a warning (image folders have none)."""
    rates = {c: probes[c].fps for c in selected if probes[c].fps}
    if rates:
        ref = selected[0] if selected[0] in rates else next(iter(rates))
        for c, f in rates.items():
            if abs(f - rates[ref]) > FPS_TOL * rates[ref]:
                # a variable-rate video's rate is its average (an mp4 that dropped a frame: 23.5 for 25)
                vfr = "".join(
                    f"; camera {x}'s video has a variable frame rate (frame intervals "
                    f"{probes[x].interval_ms[0]:.1f}-{probes[x].interval_ms[1]:.1f} ms), its fps is "
                    "an average"
                    for x in dict.fromkeys((c, ref))
                    if probes[x].vfr
                )
                raise DatasetError(
                    sources[c].path,
                    f"camera {c}: {f:g} fps, but camera {_describe(sources[ref])} "
                    f"has {rates[ref]:g} fps ({f - rates[ref]:+.3g} fps); the "
                    f"cameras must run at one rate{vfr}",
                )
    if p["fps"] is not None:
        fps = float(p["fps"])
        if rates and abs(fps - rates[ref]) > FPS_TOL * rates[ref]:
            warnings.append(f"capture.fps {fps:g} replaces the videos' {rates[ref]:g} fps")
        return fps
    if rates:
        return float(rates[ref])
    warnings.append("the frame rate is unknown (image folders): 25 fps assumed; set capture.fps")
    return 25.0


def _frame_indices(p: dict, selected: list[str], sources: dict, probes: dict) -> dict[str, list[int]]:
    """camera -> its source frame of each sequence frame (capture.frames and capture.offsets), checked
    against every camera's frame count."""
    offsets = dict(p["offsets"] or {})
    bad = [c for c in offsets if c not in selected]
    if bad:
        raise MeshtrackError(
            f"capture.offsets names camera {bad[0]}, which is not among the cameras ({', '.join(selected)})"
        )
    fr = p["frames"]
    start, step = int(fr["start"]), int(fr["step"])
    for c in selected:
        if start + int(offsets.get(c, 0)) < 0:
            raise DatasetError(
                sources[c].path,
                f"camera {c}: offset {offsets[c]} with frames.start {start} points before its first frame",
            )
    ends = {c: probes[c].frames - int(offsets.get(c, 0)) for c in selected}  # in sequence-source numbering
    if fr["stop"] is None:
        lo = min(ends, key=ends.get)
        hi = max(ends, key=ends.get)
        if ends[lo] != ends[hi]:
            raise DatasetError(
                sources[lo].path,
                f"camera {lo}: {probes[lo].frames} frames (offset {offsets.get(lo, 0)}), but "
                f"camera {_describe(sources[hi])} has {probes[hi].frames} (offset "
                f"{offsets.get(hi, 0)}): {ends[hi] - ends[lo]} frame(s) fewer; set "
                f"capture.frames.stop (at most {ends[lo]}) to use the part every camera has, or "
                "fix capture.offsets",
            )
        stop = ends[lo]
    else:
        stop = int(fr["stop"])
        for c in selected:
            if ends[c] < stop:
                raise DatasetError(
                    sources[c].path,
                    f"camera {c}: {probes[c].frames} frames (offset "
                    f"{offsets.get(c, 0)}), {stop - ends[c]} short of "
                    f"capture.frames.stop = {stop}",
                )
    seq = list(range(start, stop, step))
    if not seq:
        raise MeshtrackError(f"capture.frames selects no frame (start {start}, stop {stop}, step {step})")
    return {c: [t + int(offsets.get(c, 0)) for t in seq] for c in selected}


def _resized_cameras(p: dict, cams: dict[str, Camera], calib_path: Path) -> dict[str, Camera]:
    """The cameras for the frames as written (capture.resize)."""
    f = float(p["resize"])
    out = {}
    for c, cam in cams.items():
        w, h = max(1, int(round(cam.width * f))), max(1, int(round(cam.height * f)))
        try:
            out[c] = cam if (w, h) == (cam.width, cam.height) else cam.resized(w, h)
        except ValueError as exc:
            raise DatasetError(calib_path, f"capture.resize {f:g}: {exc}") from None
    return out


def plan(params: dict | None) -> Plan:
    """Find, probe and check a capture (module docstring); raises MeshtrackError naming what is wrong."""
    p = resolve(params)
    kind = "videos" if p["videos"] is not None else "images"
    Source = VideoSource if kind == "videos" else ImageSource
    calib_path, calibrated = _import(p, _frame_sizer(p, kind, Source))
    names = list(calibrated)
    selected = _selected_cameras(p, calib_path, calibrated)
    sources = _sources(p, names, selected, calib_path)
    probes = {c: sources[c].probe() for c in selected}
    warnings: list[str] = []
    cams = {c: calibrated[c] for c in selected}
    _check_probes(cams, sources, probes, calib_path, warnings)
    # masks from another tool: one per source frame, each of the frames' size
    masks = _sources(p, names, selected, calib_path, "masks") if p["masks"] is not None else {}
    for c, m in masks.items():
        m.check(probes[c], sources[c])
    fps = _frame_rate(p, selected, sources, probes, warnings)
    indices = _frame_indices(p, selected, sources, probes)
    return Plan(
        params=p,
        calibration=calib_path,
        cameras=cams,
        out_cameras=_resized_cameras(p, cams, calib_path),
        sources=sources,
        probes=probes,
        indices=indices,
        fps=fps,
        warnings=warnings,
        masks=masks,
    )


# ------------------------------------------------------------------ plates
def estimate_plate(
    samples: np.ndarray, tolerance: float = 12.0, method: str = "mode", max_elements: int = 20_000_000
) -> tuple[np.ndarray, np.ndarray]:
    """A clean plate from frames (S, H, W, 3) uint8 and its per-pixel confidence (H, W) float32.

    ``median``: the per-pixel, per-channel temporal median. It is the background where the
    background shows in more than half the frames. ``mode``: the colour most frames agree on
    (the sample with the most others within ``tolerance``), refined to the median of the frames
    that agree with it; it is the background wherever the background shows in more frames than
    any one colour of the moving (textured) subject, also where the subject covers the pixel
    most of the time. The confidence of a pixel is the fraction of frames within ``tolerance``
    (every channel, 0-255 units) of the plate: about the fraction of frames the background shows
    in. A subject that stands still on a pixel in most frames, in one colour, cannot be told
    from background this way. Vectorised over strips of rows (``max_elements`` bounds the
    S x S comparisons held at once).
    """
    if method not in ("median", "mode"):
        raise MeshtrackError(f"capture.plate_estimate.method must be median or mode, got {method!r}")
    S, H, W, _ = samples.shape
    plate = np.empty((H, W, 3), np.uint8)
    conf = np.empty((H, W), np.float32)
    per_row = W * (S * S if method == "mode" else S) * 3
    rows = int(max(1, min(H, max_elements // per_row)))
    for r0 in range(0, H, rows):
        x = samples[:, r0 : r0 + rows].astype(np.int16)  # (S, h, W, 3)
        if method == "median":
            est = np.round(np.median(x, axis=0)).astype(np.int16)
        else:
            agree = (np.abs(x[:, None] - x[None]).max(axis=-1) <= tolerance).sum(axis=1)  # (S, h, W)
            best = np.argmax(agree, axis=0)
            centre = np.take_along_axis(x, best[None, ..., None], axis=0)[0]
            member = np.abs(x - centre[None]).max(axis=-1) <= tolerance  # (S, h, W), the centre included
            est = np.round(np.nanmedian(np.where(member[..., None], x, np.nan), axis=0)).astype(np.int16)
        plate[r0 : r0 + rows] = est.astype(np.uint8)
        conf[r0 : r0 + rows] = (np.abs(x - est[None]).max(axis=-1) <= tolerance).mean(axis=0)
    return plate, conf


def _resize(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    import cv2

    if (img.shape[1], img.shape[0]) == tuple(size):
        return img
    shrink = size[0] < img.shape[1]
    return cv2.resize(img, tuple(size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def _plate_file(folder: Path, camera: str) -> Path:
    hits = [
        folder / f"{camera}{e}"
        for e in (*IMAGE_EXTS, *(x.upper() for x in IMAGE_EXTS))
        if (folder / f"{camera}{e}").is_file()
    ]
    if not hits:
        raise DatasetError(folder, f"camera {camera}: no clean plate {camera}.png (or .jpg) in capture.plates")
    return hits[0]


# ------------------------------------------------------------------ scan and template
def read_scan(path, units: str = "m", scene_cameras: list[Camera] | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """The user's scan (PLY, OBJ, GLB) in metres: vertices, faces and what was fixed.

    Degenerate faces (a repeated vertex or zero area) are dropped and unreferenced vertices
    removed (the others keep their order), each with a warning saying how many. ``units``
    ``auto`` takes the unit that makes the scan's largest extent 0.3-3 m (a person).
    """
    from meshtrack.data.mesh import read_mesh

    path = Path(path)
    V, F = read_mesh(path)
    notes = {}
    extent = float((V.max(axis=0) - V.min(axis=0)).max())
    if units == "auto":
        fits = [u for u in ("m", "cm", "mm") if 0.3 <= extent * UNITS[u] <= 3.0]
        if not fits:
            raise DatasetError(
                path,
                f"scan_units auto: the scan's largest extent is {extent:g}, a person in "
                "no unit of m, cm, mm; give capture.scan_units",
            )
        units = fits[0]
        notes["units_judged"] = units
    V = V * UNITS[units]
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2]) | (area2 <= 1e-14)
    if degenerate.any():
        log.warning("%s: %d degenerate face(s) (a repeated vertex or zero area) dropped", path, degenerate.sum())
        F = F[~degenerate]
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    if not used.all():
        log.warning("%s: %d unreferenced vertex(es) removed (the others keep their order)", path, (~used).sum())
        remap = np.cumsum(used) - 1
        V, F = V[used], remap[F].astype(np.int32)
    notes.update(
        degenerate_faces=int(degenerate.sum()),
        unreferenced_vertices=int((~used).sum()),
        units=units,
        vertices=int(len(V)),
        faces=int(len(F)),
    )
    return V, F, notes


def template_from_hull(
    cameras: list[Camera],
    images: list[np.ndarray],
    plates: list[np.ndarray],
    samples: list[list[np.ndarray]],
    faces: int,
    silhouettes: dict | None = None,
    hull: dict | None = None,
    masks: list[np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """A template without a scan: frame 0's silhouettes (``masks`` when given, else background
    subtraction against the plates, meshtrack.imaging.silhouettes), their visual hull (meshtrack.alignment.hull), remeshed isotropically to
    about ``faces`` triangles (pymeshlab), one closed oriented manifold. It is as coarse as the
    hull: concavities no camera sees (between the legs, the armpits) stay filled."""
    from meshtrack.alignment.hull import visual_hull
    from meshtrack.imaging.silhouettes import check_plate, estimate_thresholds, silhouette
    from meshtrack.synthetic.body import _check_closed, _decimate, _isotropic

    if masks is None:
        masks = []
        for cam, img, plate, smp in zip(cameras, images, plates, samples):
            thr = estimate_thresholds(smp, plate, silhouettes)
            check_plate(thr, cam.name, silhouettes)
            masks.append(silhouette(img, plate, thr, silhouettes))
    h = visual_hull(cameras, masks, hull, log)
    # as the synthetic bodies are meshed: the dense marching-cubes surface first decimated to
    # 4x the target (so remeshing has less to do), then remeshed isotropically to the target
    V, F = _isotropic(*_decimate(h.vertices, h.faces, 4 * int(faces)), int(faces))
    V, F, pieces = largest_piece(V, F)
    if pieces["dropped"]:
        log.warning(
            "the hull template: kept the largest of %d pieces, dropped %d holding %.1f %% of the "
            "volume (ghosts where few cameras' cones meet beside the subject, or crumbs of noisy "
            "silhouettes; a scan or more cameras avoid this)",
            pieces["pieces"],
            pieces["dropped"],
            100 * pieces["dropped_volume_share"],
        )
    try:
        _check_closed(V, F, "the largest piece of the hull template")
    except RuntimeError as exc:
        raise MeshtrackError(
            f"{exc}: the visual hull of frame 0 did not remesh into a closed manifold "
            "surface; give capture.scan, or larger frames (capture.resize, a finer "
            "hull.resolution)"
        ) from None
    return (
        V,
        F,
        {
            "hull": h.stats,
            "vertices": int(len(V)),
            "faces": int(len(F)),
            "pieces": pieces,
            "silhouette_area": [float(m.mean()) for m in masks],
        },
    )


def largest_piece(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """The connected piece of mesh (V, F) of largest enclosed volume (by area where every piece
    encloses none), its vertices in their order, oriented outwards, and what was dropped:
    ``{"pieces", "dropped", "volume_m3"`` (the kept piece's), ``"dropped_volume_share"}`` (of the
    pieces' total volume)."""
    from meshtrack.geometry.laplacian import connected_components

    F = np.asarray(F, np.int64)
    _, vlab = connected_components(F, len(V))
    flab = vlab[F[:, 0]]
    labels, flab = np.unique(flab, return_inverse=True)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    signed = np.bincount(flab, np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0, len(labels))
    vol = np.abs(signed)
    area = np.bincount(flab, np.linalg.norm(np.cross(b - a, c - a), axis=1) / 2.0, len(labels))
    size = vol if vol.max() > 0 else area
    keep = int(np.argmax(size))
    info = {
        "pieces": int(len(labels)),
        "dropped": int(len(labels) - 1),
        "volume_m3": float(vol[keep]),
        "dropped_volume_share": float(1.0 - vol[keep] / vol.sum()) if vol.sum() > 0 else 0.0,
    }
    if len(labels) == 1:
        return V, np.ascontiguousarray(F if signed[keep] >= 0 else F[:, ::-1], dtype=np.int32), info
    Fk = F[flab == keep]
    used = np.zeros(len(V), bool)
    used[Fk.ravel()] = True
    remap = np.cumsum(used) - 1
    Vk, Fk = V[used], remap[Fk]
    if signed[keep] < 0:
        Fk = Fk[:, ::-1]
    return Vk, np.ascontiguousarray(Fk, dtype=np.int32), info


# ------------------------------------------------------------------ signature (DAG-time cache)
def _stat_paths(p: dict) -> list[Path]:
    out = []
    for key in ("videos", "images", "plates", "masks", "scan"):
        v = p.get(key)
        if isinstance(v, dict):
            out.extend(Path(x) for x in v.values())
        elif v:
            out.append(Path(v))
    out.append(Path(p["calibration"]["file"]))
    return out


def input_files(params: dict | None) -> list[Path]:
    """Every existing file the capture's settings name (folders listed recursively)."""
    out = []
    for root in _stat_paths(resolve(params)):
        if root.is_dir():
            out.extend(sorted(q for q in root.rglob("*") if q.is_file() and not q.name.startswith(".")))
        elif root.is_file():
            out.append(root)
    return out


def signature(params: dict | None) -> str:
    """A hash of the capture settings and of the size and time of every file they name, so a
    dataset ingested from them is known to be current without decoding again."""
    p = resolve(params)
    h = hashlib.sha256(json.dumps(p, sort_keys=True, default=str).encode())
    for q in input_files(p):
        st = q.stat()
        h.update(f"{q}|{st.st_size}|{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def cameras_and_frames(params: dict | None, root: str | Path) -> dict:
    """``{"cameras": [...], "frames": F}`` of a capture, for building the workflow's DAG: from the
    dataset's ingest report when it was made from exactly these settings and files, else by
    :func:`plan` (which decodes every video once)."""
    report = Path(root) / REPORT
    sig = signature(params)
    if report.is_file():
        try:
            r = json.loads(report.read_text())
            if r.get("signature") == sig:
                return {"cameras": list(r["cameras"]), "frames": int(r["frames"])}
        except (ValueError, KeyError):
            pass
    pl = plan(params)
    return {"cameras": pl.names, "frames": pl.frames}


# ------------------------------------------------------------------ ingest
def _inside(a: Path, b: Path) -> bool:
    a, b = a.resolve(), b.resolve()
    return a == b or b in a.parents


def _prepare_root(root: Path, p: dict) -> None:
    for q in _stat_paths(p):
        if q.exists() and (_inside(root, q) or _inside(q, root)):
            raise MeshtrackError(
                f"{root}: the dataset would be written into (or over) the capture's own "
                f"{q}; choose another sequence name or output folder"
            )
    if not root.exists() or (root.is_dir() and not any(root.iterdir())):
        return
    if (root / REPORT).is_file():
        shutil.rmtree(root)  # a dataset this module wrote before
        return
    raise MeshtrackError(
        f"{root}: exists and is not a dataset written by meshtrack's ingest; not "
        "overwriting it (move it away or choose another sequence name)"
    )


def _write_frames(w, pl: Plan, c: str, size: tuple[int, int], plate_frames: set, frame0: list) -> tuple[dict, list]:
    """Write camera ``c``'s sequence frames at ``size`` (frame 0 appended to ``frame0``).

    Returns (source frame -> sequence frame, the frames sampled for its plate).
    """
    from meshtrack.workflow.runtime import Progress

    F = pl.frames
    k_of = {s: k for k, s in enumerate(pl.indices[c])}
    samples = []
    progress = Progress(log, F, f"frame of {c}")
    for s, img in pl.sources[c].read(pl.indices[c]):
        k = k_of[s]
        img = _resize(img, size)
        w.write_frame(c, k, img)
        if k in plate_frames:
            samples.append(img)
        if k == 0:
            frame0.append(img)
        if k % 50 == 49 or k == F - 1:
            progress.step(n=k + 1 - progress.done)
    return k_of, samples


def _write_masks(w, pl: Plan, c: str, size: tuple[int, int], k_of: dict, mask0: list) -> dict:
    """Write camera ``c``'s masks from another tool as its silhouettes (frame 0's appended to ``mask0``);
    the report's entry for them."""
    p = pl.params
    ms, area = pl.masks[c], []
    for s, m in ms.read(pl.indices[c], pl.probes[c], size, float(p["mask_threshold"]), bool(p["mask_invert"])):
        w.write_silhouette(c, k_of[s], m)
        area.append(float(m.mean()))
        if k_of[s] == 0:
            mask0.append(m)
    return {
        "source": str(ms.path),
        "files": len(ms.files),
        "alpha": ms.alpha,
        "full_scale": ms.scale,
        "threshold": float(p["mask_threshold"]),
        "inverted": bool(p["mask_invert"]),
        "mean_area": float(np.mean(area)),
        "empty": int(sum(a == 0 for a in area)),
    }


def _clean_plate(w, pl: Plan, c: str, size: tuple[int, int], samples: list) -> tuple[np.ndarray, dict]:
    """Camera ``c``'s clean plate at ``size``: the given one (checked against the frames' size) or one
    estimated from ``samples`` or the whole take (its confidence written); the report's entry for it."""
    from meshtrack.data.atomic import write_image
    from meshtrack.data.dataset import read_rgb
    from meshtrack.imaging.silhouettes import sample_frames

    p = pl.params
    if p["plates"] is not None:
        pf = _plate_file(Path(p["plates"]), c)
        plate = read_rgb(pf)
        if (plate.shape[1], plate.shape[0]) != (pl.cameras[c].width, pl.cameras[c].height):
            raise DatasetError(
                pf,
                f"camera {c}: the clean plate is {plate.shape[1]}x{plate.shape[0]}, "
                f"its frames {pl.cameras[c].width}x{pl.cameras[c].height}",
            )
        return _resize(plate, size), {"source": str(pf)}
    est = p["plate_estimate"]
    src_frames = pl.probes[c].frames
    if est["frames"] == "all" and src_frames > pl.frames:  # the whole take, not only the frames used
        idx = sample_frames(src_frames, int(est["samples"]))
        pool = [_resize(img, size) for _, img in pl.sources[c].read(idx)]
    else:
        pool = samples
    plate, conf = estimate_plate(np.stack(pool), float(est["tolerance"]), est["method"])
    unreliable = conf < float(est["min_confidence"])
    write_image(w.tmp / "ingest" / "plate_confidence" / f"{c}.png", np.round(conf * 255).astype(np.uint8))
    log.info(
        "camera %s: plate estimated from %d frames of the %s; %.1f%% of it unreliable (confidence < %g)",
        c,
        len(pool),
        "whole take" if pool is not samples else "sequence",
        100 * unreliable.mean(),
        est["min_confidence"],
    )
    return plate, {
        "estimated_from_frames": len(pool),
        "from": "all" if pool is not samples else "sequence",
        "unreliable_fraction": float(unreliable.mean()),
        "mean_confidence": float(conf.mean()),
    }


def _template(pl: Plan, frame0, plates, thr_samples, mask0, silhouettes, hull):
    """The template: the scan (capture.scan) or, without one, the visual hull of frame 0; (V, F, report entry)."""
    p = pl.params
    if p["scan"] is not None:
        V, Fc, template = read_scan(p["scan"], p["scan_units"])
        template["source"] = str(p["scan"])
        return V, Fc, template
    V, Fc, template = template_from_hull(
        list(pl.out_cameras.values()),
        frame0,
        plates,
        thr_samples,
        int(p["template"]["faces"]),
        silhouettes,
        hull,
        masks=mask0 if pl.masks else None,
    )
    template["source"] = "visual hull of frame 0"
    log.info(
        "template: the visual hull of frame 0, remeshed to %d vertices / %d faces (coarser than a scan)",
        template["vertices"],
        template["faces"],
    )
    return V, Fc, template


def ingest(
    root: str | Path,
    params: dict | None,
    silhouettes: dict | None = None,
    hull: dict | None = None,
    plan_: Plan | None = None,
) -> dict:
    """Write the dataset of a capture to ``root`` atomically; returns the report (report.json)."""
    from meshtrack.data.atomic import write_json
    from meshtrack.data.dataset import DatasetWriter
    from meshtrack.imaging.silhouettes import sample_frames

    root = Path(root)
    pl = plan_ or plan(params)
    p = pl.params
    for w in pl.warnings:
        log.warning("%s", w)
    _prepare_root(root, p)
    F = pl.frames
    plate_frames = set(sample_frames(F, int(p["plate_estimate"]["samples"])))
    subject = p["subject"] or f"capture: {p['videos'] or p['images']}"
    rep_cams = {}
    frame0, plates, thr_samples, mask0 = [], [], [], []
    with DatasetWriter(root, pl.out_cameras, fps=pl.fps, frames=F, subject=str(subject)) as w:
        for c in pl.names:
            src, out = pl.sources[c], pl.out_cameras[c]
            size = (out.width, out.height)
            k_of, samples = _write_frames(w, pl, c, size, plate_frames, frame0)
            entry = {
                "source": str(src.path),
                "kind": src.kind,
                "probe": pl.probes[c].to_dict(),
                "offset": int(p["offsets"].get(c, 0)),
                "first_source_frame": pl.indices[c][0],
                "last_source_frame": pl.indices[c][-1],
                "calibrated_size": [pl.cameras[c].width, pl.cameras[c].height],
                "size": list(size),
            }
            if c in pl.masks:
                entry["masks"] = _write_masks(w, pl, c, size, k_of, mask0)
            if p["plates"] is None and pl.masks:
                entry["plate"] = {"none": "masks given"}  # DATASET.md: plates optional with silhouettes/
                rep_cams[c] = entry
                continue
            plate, entry["plate"] = _clean_plate(w, pl, c, size, samples)
            w.write_background(c, plate)
            plates.append(plate)
            thr_samples.append(samples[: max(1, int((silhouettes or {}).get("estimate_frames", 5)))])
            rep_cams[c] = entry
        V, Fc, template = _template(pl, frame0, plates, thr_samples, mask0, silhouettes, hull)
        w.write_scan(V, Fc)
        report = {
            "signature": signature(p),
            "cameras": pl.names,
            "frames": F,
            "fps": pl.fps,
            "calibration": str(pl.calibration),
            "resize": float(p["resize"]),
            "frames_selected": {"start": int(p["frames"]["start"]), "step": int(p["frames"]["step"])},
            "per_camera": rep_cams,
            "template": template,
            "warnings": pl.warnings,
        }
        write_json(w.tmp / REPORT, report)
        (w.tmp / "ingest" / "report.md").write_text(report_markdown(report))
    return report


def _masks_cell(m: dict | None) -> str:
    if not m:
        return "-"
    scale = {1.0: "0/1", 255.0: "8-bit", 65535.0: "16-bit"}.get(m["full_scale"], f"scale {m['full_scale']}")
    return (
        f"{m['source']}, {scale}{', alpha' if m['alpha'] else ''}{', inverted' if m['inverted'] else ''}, "
        f"> {m['threshold']:g}, mean area {100 * m['mean_area']:.1f} %, {m['empty']} empty"
    )


def report_markdown(r: dict) -> str:
    lines = [
        "# Ingest report",
        "",
        f"{len(r['cameras'])} cameras, {r['frames']} frames at {r['fps']:g} fps, "
        f"calibration {r['calibration']}, resize {r['resize']:g}.",
        "",
        "| camera | source | decoded frames | header frames | fps | rotation | size in | size out | "
        "frames used | plate | unreliable plate | masks |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c, e in r["per_camera"].items():
        pr = e["probe"]
        pl = e["plate"]
        unrel = f"{100 * pl['unreliable_fraction']:.1f} %" if "unreliable_fraction" in pl else "-"
        lines.append(
            f"| {c} | {e['source']} | {pr['frames']} | {pr['header_frames'] if pr['header_frames'] is not None else '-'} "
            f"| {pr['fps'] if pr['fps'] else '-'} | {pr['rotation']} | {pr['width']}x{pr['height']} | "
            f"{e['size'][0]}x{e['size'][1]} | {e['first_source_frame']}-{e['last_source_frame']} | "
            f"{'given' if 'source' in pl else 'none' if 'none' in pl else 'estimated'} | {unrel} | "
            f"{_masks_cell(e.get('masks'))} |"
        )
    t = r["template"]
    lines += ["", f"Template: {t['source']}, {t['vertices']} vertices, {t['faces']} faces."]
    if r["warnings"]:
        lines += ["", "Warnings:", ""] + [f"- {w}" for w in r["warnings"]]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ command line
def main(argv=None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(
        prog="python -m meshtrack.data.ingest",
        description="Turn a capture (one video or image folder per camera, a "
        "calibration) into a meshtrack dataset folder.",
    )
    ap.add_argument(
        "frames",
        type=Path,
        help="folder of one video per camera (named after the camera) or of one image folder per camera",
    )
    ap.add_argument("--calibration", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True, help="the dataset folder to write")
    ap.add_argument("--format", default="auto")
    ap.add_argument("--units", choices=tuple(UNITS), default=None, help="the calibration's unit")
    ap.add_argument("--scan", type=Path, default=None)
    ap.add_argument("--scan-units", choices=(*UNITS, "auto"), default="m")
    ap.add_argument("--plates", type=Path, default=None)
    ap.add_argument(
        "--masks",
        type=Path,
        default=None,
        help="folder of one mask folder per camera (another tool's masks, one per frame; replace the plates)",
    )
    ap.add_argument("--mask-threshold", type=float, default=0.5, help="fraction of the masks' full scale")
    ap.add_argument("--mask-invert", action="store_true", help="the masks mark the background")
    ap.add_argument("--cameras", default=None, help="comma-separated subset")
    ap.add_argument("--frames", dest="range", default=None, help="A:B (B exclusive)")
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--offsets", default=None, help="cam=N,...")
    ap.add_argument("--resize", type=float, default=1.0)
    ap.add_argument("--fps", type=float, default=None)
    a = ap.parse_args(argv)
    images = a.frames.is_dir() and any(q.is_dir() for q in a.frames.iterdir())
    params = {
        ("images" if images else "videos"): str(a.frames),
        "calibration": {"file": str(a.calibration), "format": a.format, "units": a.units},
        "scan": str(a.scan) if a.scan else None,
        "scan_units": a.scan_units,
        "plates": str(a.plates) if a.plates else None,
        "resize": a.resize,
        "fps": a.fps,
        "masks": str(a.masks) if a.masks else None,
        "mask_threshold": a.mask_threshold,
        "mask_invert": a.mask_invert,
        "frames": {"start": 0, "stop": None, "step": a.step},
    }
    if a.cameras:
        params["cameras"] = a.cameras.split(",")
    if a.range:
        lo, _, hi = a.range.partition(":")
        params["frames"].update(start=int(lo or 0), stop=int(hi) if hi else None)
    if a.offsets:
        params["offsets"] = {k: int(v) for k, v in (x.split("=") for x in a.offsets.split(","))}
    from meshtrack.workflow.runtime import setup_logging

    setup_logging(None, "meshtrack.data.ingest")
    try:
        r = ingest(a.out, params)
    except MeshtrackError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(report_markdown(r))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
