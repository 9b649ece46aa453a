"""A dataset written out as a real capture would arrive (meshtrack.data.ingest's input): one mp4 per
camera, the calibration as another tool writes it (an Anipose TOML in mm, or EasyMocap's
intri/extri.yml without image sizes), optionally the clean plates and the scan. Used by
tests/test_ingest.py, tests/test_capture_workflow.py and bench/bench_capture.py."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
from test_calibration_formats import easymocap_write, write_toml


def opencv_of(cam):
    """K (OpenCV pixel frame: top-left pixel centre at 0, 0), Rodrigues vector, translation."""
    K = cam.K.copy()
    K[0, 2] -= 0.5
    K[1, 2] -= 0.5
    return K, cv2.Rodrigues(cam.R)[0].ravel(), cam.t


def write_anipose(path, cams, sizes=None):
    tables = {}
    for i, (n, cam) in enumerate(cams.items()):
        K, r, t = opencv_of(cam)
        tables[f"cam_{i}"] = {
            "name": n,
            "size": list((sizes or {}).get(n, (cam.width, cam.height))),
            "matrix": K.tolist(),
            "distortions": [0.0] * 4,
            "rotation": r.tolist(),
            "translation": (t * 1000).tolist(),
        }  # Anipose: board units, here mm
    write_toml(path, tables)
    return path


def write_easymocap_no_size(folder, cams):
    folder.mkdir(parents=True, exist_ok=True)
    intri, extri = {"names": ("list", list(cams))}, {"names": ("list", list(cams))}
    for n, cam in cams.items():
        K, r, t = opencv_of(cam)
        intri[f"K_{n}"] = ("mat", K)
        intri[f"dist_{n}"] = ("mat", np.zeros((1, 5)))
        extri[f"R_{n}"] = ("mat", r[:, None])
        extri[f"T_{n}"] = ("mat", t[:, None])
    easymocap_write(folder / "intri.yml", intri)
    easymocap_write(folder / "extri.yml", extri)
    return folder


def write_video(path, frames, fps=25.0, fourcc="mp4v"):
    """mp4v at OpenCV's default bitrate (lossy), or FFV1 (lossless; in .mkv)."""
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    assert vw.isOpened()
    for f in frames:
        vw.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    vw.release()


def write_video_av(path, frames, fps=25.0, rotation=0, times_ms=None):
    """With PyAV, what OpenCV's writer cannot: rotation metadata and free frame timestamps.

    ``frames`` (RGB) are as a player shows them; they are stored turned counter-clockwise by
    ``rotation`` degrees (a multiple of 90) with a display matrix saying "turn clockwise by
    ``rotation``", as a phone held upright writes its landscape sensor's frames. OpenCV reads that
    back as CAP_PROP_ORIENTATION_META = ``rotation``. FFmpeg's display matrix angle is
    counter-clockwise (av_display_rotation_get; PyAV's VideoStream.set_display_rotation takes
    the same convention), hence ``-rotation``. ``times_ms``: each frame's timestamp in ms
    (default k * 1000 / fps), on a 1/1000 s time base. Lossless: FFV1 (bgr0) in .mkv, x264 RGB at
    qp 0 in .mp4."""
    import fractions

    import av

    path = Path(path)
    k = (int(rotation) // 90) % 4
    stored = [np.ascontiguousarray(np.rot90(f, k)) for f in frames]
    times = np.arange(len(frames)) * 1000.0 / fps if times_ms is None else np.asarray(times_ms)
    codec, pix, opts = {".mkv": ("ffv1", "bgr0", {}), ".mp4": ("libx264rgb", "rgb24", {"qp": "0"})}[path.suffix]
    tb = fractions.Fraction(1, 1000)
    with av.open(str(path), "w") as out:
        s = out.add_stream(codec, rate=fractions.Fraction(fps).limit_denominator(1001), options=opts)
        s.height, s.width = stored[0].shape[:2]
        s.pix_fmt = pix
        s.time_base = s.codec_context.time_base = tb
        if rotation:
            s.set_display_rotation(-float(rotation))
        for f, t in zip(stored, times):
            vf = av.VideoFrame.from_ndarray(f, format="rgb24")
            vf.pts, vf.time_base = int(round(t)), tb
            out.mux(s.encode(vf))
        out.mux(s.encode())


def write_capture(ds, out: Path, codec: str = "mp4v") -> Path:
    """``out``/videos/<cam>.mp4 (at the dataset's fps; .mkv for codec FFV1), calibration.toml (Anipose, mm),
    easymocap/ (intri/extri.yml, no sizes), plates/<cam>.png and scan.ply, from Dataset ``ds``."""
    out = Path(out)
    (out / "videos").mkdir(parents=True)
    (out / "plates").mkdir()
    for c in ds.camera_names:
        write_video(
            out / "videos" / f"{c}.{'mkv' if codec == 'FFV1' else 'mp4'}",
            [ds.frame(c, t) for t in range(ds.num_frames)],
            ds.info.fps,
            codec,
        )
        shutil.copy(ds.background_path(c), out / "plates" / f"{c}.png")
    write_anipose(out / "calibration.toml", ds.cameras)
    write_easymocap_no_size(out / "easymocap", ds.cameras)
    shutil.copy(ds.root / "scan.ply", out / "scan.ply")
    return out


def tree_state(root: Path) -> dict:
    """Every file under ``root``: (size, mtime_ns, sha of its bytes), to show a folder unchanged."""
    import hashlib

    return {
        str(q.relative_to(root)): (q.stat().st_size, q.stat().st_mtime_ns, hashlib.sha256(q.read_bytes()).hexdigest())
        for q in sorted(Path(root).rglob("*"))
        if q.is_file()
    }


def first_frames(ds, out: Path, n: int) -> Path:
    """A dataset folder of ``ds``'s first ``n`` frames (frames, plates, calibration, scan, true
    vertices and silhouettes; no flow), written with meshtrack.data.dataset.DatasetWriter."""
    from meshtrack.data.dataset import DatasetWriter

    with DatasetWriter(out, ds.cameras, fps=ds.info.fps, frames=n, subject=ds.info.subject) as w:
        w.write_scan(*ds.scan)
        for c in ds.camera_names:
            w.write_background(c, ds.background(c))
            for t in range(n):
                w.write_frame(c, t, ds.frame(c, t))
                w.write_gt_silhouette(c, t, ds.gt_silhouette(c, t))
        w.write_gt_vertices(np.asarray(ds.gt_vertices[:n]))
    return Path(out)


def surface_distances_mm(motion, faces, truth, truth_faces, n: int = 20000):
    """Per frame: mean distance of the tracked surface to the true one and of the true to the
    tracked (from ``n`` area-weighted samples of each, meshtrack.alignment.align.surface_samples), mm. For a
    template whose vertices are not the scan's (the hull template)."""
    from scipy.spatial import cKDTree

    from meshtrack.alignment.align import surface_samples

    rng = np.random.default_rng(0)
    acc, comp = [], []
    for Vt, Gt in zip(motion, truth):
        g = surface_samples(np.asarray(Gt, float), truth_faces, n, rng)
        m = surface_samples(np.asarray(Vt, float), faces, n, rng)
        acc.append(cKDTree(g).query(m)[0].mean() * 1000)
        comp.append(cKDTree(m).query(g)[0].mean() * 1000)
    return np.asarray(acc), np.asarray(comp)
