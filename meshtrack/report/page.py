"""A tracked sequence's report: Fig.-7 panels, overlay videos, exports and an HTML page.

Pictures (all 8-bit RGB, the input frame's size unless stated):

- :func:`shade_mesh`: the mesh rendered from a camera, smooth Lambert shading
  with a head light and a light from above;
- :func:`draw_overlay`: the input frame with the rendered mesh's outline drawn
  over it (and, when given, the video silhouette's outline in a second colour);
- :func:`fig7_panel`: input frame | shaded mesh | overlay side by side,
  (H, 3 W, 3), as the paper's Fig. 7 compares input and result.

:func:`build_report` writes a whole report folder (layout in README.md,
"report"): panels for chosen frames, an mp4 per camera of the overlay over the
sequence (with an animated WebP preview that browsers play inline), the
animated glTF, per-frame PLYs, one NPZ, plots of the per-frame metrics and an
``index.html`` that links everything with relative paths and opens offline.
"""

from __future__ import annotations

import html
import math
import shutil
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path, write_image, write_json
from meshtrack.data.cameras import Camera, mean_up
from meshtrack.data.mesh import vertex_normals
from meshtrack.evaluation.evaluate import read_per_frame_csv
from meshtrack.export.formats import write_exports
from meshtrack.imaging.render import MeshScene, Render
from meshtrack.report.player import PLAYER_CSS, player_html, write_player

MESH_RGB = (205, 212, 228)
BACKGROUND_RGB = (28, 28, 32)
CONTOUR_RGB = (40, 255, 90)  # the tracked mesh's outline
SILHOUETTE_RGB = (255, 60, 200)  # the video silhouette's outline


# ------------------------------------------------------------------ pictures
def shade_mesh(
    render: Render,
    vertices: np.ndarray,
    faces: np.ndarray,
    camera: Camera,
    up: np.ndarray | None = None,
    normals: np.ndarray | None = None,
) -> np.ndarray:
    """The mesh as the camera sees it, shaded: (H, W, 3) uint8.

    render: ``MeshScene(vertices, faces).render(camera)``; vertices (V, 3);
    up (3,): world up for the light from above (default: the camera's image up).
    Smooth shading from interpolated vertex normals; two-sided (scan holes show
    their inside darker, not black).
    """
    if normals is None:
        normals = vertex_normals(np.asarray(vertices, dtype=np.float64), faces)
    H, W = render.tri.shape
    img = np.empty((H, W, 3), dtype=np.uint8)
    img[:] = BACKGROUND_RGB
    m = render.mask
    if not m.any():
        return img
    tri, b = render.tri[m], render.bary[m]
    n = np.einsum("nk,nkc->nc", b, normals[faces[tri]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    d = camera.pixel_directions[m].astype(np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    facing = -np.einsum("nc,nc->n", n, d)
    u = camera.up if up is None else np.asarray(up, dtype=np.float64)
    top = np.einsum("nc,c->n", n, u / np.linalg.norm(u))
    light = 0.18 + 0.67 * np.abs(facing) + 0.15 * np.clip(top, 0, 1)
    light = np.where(facing < 0, 0.55 * light, light)  # back faces (inside of holes)
    img[m] = np.clip(light[:, None] * np.asarray(MESH_RGB, dtype=np.float64), 0, 255).astype(np.uint8)
    return img


def auto_thickness(width: int, height: int) -> int:
    """Outline thickness in pixels for an image: about 1/400 of its larger side, at least 1."""
    return max(1, int(round(max(width, height) / 400)))


def mask_outline(mask: np.ndarray, thickness: int = 1) -> np.ndarray:
    """(H, W) bool band of ``thickness`` pixels along the inside of the mask's border."""
    import cv2

    m = np.asarray(mask, dtype=np.uint8)
    if thickness < 1 or not m.any():
        return np.zeros(m.shape, dtype=bool)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * thickness + 1, 2 * thickness + 1))
    eroded = cv2.erode(m, k, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return (m > 0) & (eroded == 0)


def draw_overlay(
    frame: np.ndarray,
    mesh_mask: np.ndarray,
    video_mask: np.ndarray | None = None,
    thickness: int | None = None,
    tint: float = 0.0,
) -> np.ndarray:
    """The frame (H, W, 3) uint8 with the mesh's outline (green) over it.

    The mesh's area can be tinted towards green (``tint`` in [0, 1], default none); the video
    silhouette's outline, if ``video_mask`` is given, is drawn in magenta under
    the mesh's, so where the two lines part the tracking is off.
    """
    H, W = mesh_mask.shape
    t = auto_thickness(W, H) if thickness is None else int(thickness)
    out = np.asarray(frame, dtype=np.uint8).copy()
    if tint > 0:
        tinted = out[mesh_mask].astype(np.float32) * (1 - tint) + tint * np.asarray(CONTOUR_RGB, np.float32)
        out[mesh_mask] = tinted.astype(np.uint8)
    if video_mask is not None:
        out[mask_outline(video_mask, max(1, t))] = SILHOUETTE_RGB
    out[mask_outline(mesh_mask, t)] = CONTOUR_RGB
    return out


def fig7_panel(frame: np.ndarray, shaded: np.ndarray, overlay: np.ndarray, gap: int = 0) -> np.ndarray:
    """Input frame | shaded mesh | overlay side by side: (H, 3 W + 2 gap, 3) uint8."""
    H = frame.shape[0]
    sep = np.full((H, gap, 3), 255, dtype=np.uint8)
    parts = [frame, sep, shaded, sep, overlay] if gap else [frame, shaded, overlay]
    return np.concatenate(parts, axis=1)


def choose_frames(n_frames: int, frames: list[int] | None, count: int) -> list[int]:
    """Frame indices for the panels: ``frames`` (negative counts from the end) or
    ``count`` frames evenly spread from the first to the last; sorted, unique, in range."""
    if frames:
        out = [f + n_frames if f < 0 else f for f in frames]
        bad = [f for f, o in zip(frames, out) if not 0 <= o < n_frames]
        if bad:
            from meshtrack.errors import MeshtrackError

            raise MeshtrackError(f"report.frames: frame(s) {bad} outside 0..{n_frames - 1}")
        return sorted(set(out))
    count = max(1, min(int(count), n_frames))
    return sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, count)})


# ------------------------------------------------------------------ video
class VideoSink:
    """Frames to a video file: mp4 (MPEG-4 Part 2, 'mp4v') through OpenCV, else
    Motion-JPEG in an .avi, else nothing (``path`` is None and ``reason`` says why).

    OpenCV's headless wheels carry no H.264 encoder; mp4v plays in VLC,
    QuickTime, mpv and most editors but not inline in every browser, which is
    why the report also writes an animated WebP preview. Odd frame sizes are
    padded by one black pixel (encoders need even sizes).
    """

    def __init__(self, path: str | Path, fps: float, width: int, height: int):
        import cv2

        self.size = (width + width % 2, height + height % 2)
        self.path: Path | None = None
        self.reason = ""
        self._writer = None
        self.frames = 0
        base = Path(path)
        for fourcc, suffix in (("mp4v", ".mp4"), ("MJPG", ".avi")):
            p = base.with_suffix(suffix)
            p.parent.mkdir(parents=True, exist_ok=True)
            w = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*fourcc), float(fps), self.size)
            if w.isOpened():
                self._writer, self.path, self.codec = w, p, fourcc
                break
            w.release()
            if p.exists():
                p.unlink()
            self.reason += f"{fourcc}{suffix}: OpenCV could not open an encoder; "
        self.codec = getattr(self, "codec", None)

    def write(self, rgb: np.ndarray) -> None:
        import cv2

        if self._writer is None:
            return
        H, W = rgb.shape[:2]
        if (W, H) != self.size:
            pad = np.zeros((self.size[1], self.size[0], 3), dtype=np.uint8)
            pad[:H, :W] = rgb
            rgb = pad
        self._writer.write(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> Path | None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        return self.path


class PreviewSink:
    """An animated WebP (Pillow) of downscaled frames, for inline playback in the HTML page.

    Frames are kept JPEG-compressed in memory (a few tens of kB each) and
    decoded one at a time while encoding; with more than ``max_frames`` frames
    every n-th is kept (and shown n times as long), so a long sequence's
    preview stays small.
    """

    def __init__(self, path: str | Path, fps: float, width: int, total_frames: int, max_frames: int = 250):
        self.path, self.fps, self.width = Path(path), float(fps), int(width)
        self.every = max(1, math.ceil(total_frames / max_frames))
        self.seen = 0
        self.encoded: list[bytes] = []

    def write(self, rgb: np.ndarray) -> None:
        import cv2

        self.seen += 1
        if (self.seen - 1) % self.every:
            return
        H, W = rgb.shape[:2]
        w = min(self.width, W)
        h = max(1, int(round(H * w / W)))
        small = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA) if w != W else rgb
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
        self.encoded.append(buf.tobytes())

    def close(self) -> Path | None:
        import cv2
        from PIL import Image

        if not self.encoded:
            return None

        def decode(b):
            img = cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR)
            return Image.fromarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))

        duration = max(20, int(round(1000.0 * self.every / self.fps)))
        with atomic_path(self.path) as tmp:
            decode(self.encoded[0]).save(
                tmp,
                format="WEBP",
                save_all=True,
                append_images=(decode(b) for b in self.encoded[1:]),
                duration=duration,
                loop=0,
                quality=70,
                method=4,
            )
        self.encoded = []
        return self.path


# ------------------------------------------------------------------ plots
def plot_per_frame(columns: dict[str, np.ndarray], path: str | Path, title: str = "") -> None:
    """Per-frame metrics in a 2 x 2 figure (PNG): vertex error, E_ov, volume change, MQLT."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = columns.get("frame", np.arange(len(next(iter(columns.values())))))
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    panels = [
        (axes[0, 0], [("error_mean_mm", "mean"), ("error_max_mm", "max")], "vertex error vs ground truth (mm)"),
        (
            axes[0, 1],
            [("eov_pct", "the motion"), ("truth_eov_pct", "the true mesh: the silhouettes' share")],
            "silhouette overlap error E_ov (%)",
        ),
        (axes[1, 0], [("volume_change_pct", "")], "volume change vs frame 0 (%)"),
        (axes[1, 1], [("mqlt", "")], "mesh quality MQLT (Frobenius aspect - 1)"),
    ]
    for ax, series, label in panels:
        drawn = named = 0
        for key, name in series:
            y = columns.get(key)
            if y is not None and np.isfinite(y).any():
                ax.plot(frames, y, label=name or None, lw=1.6)
                drawn += 1
                named += bool(name)
        if not drawn:
            ax.text(
                0.5,
                0.5,
                "not available\n(no ground truth)" if "error" in label else "not available",
                ha="center",
                va="center",
                transform=ax.transAxes,
                color="grey",
            )
        if named > 1:
            ax.legend(fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    from matplotlib.ticker import MaxNLocator

    for ax in axes[1]:
        ax.set_xlabel("frame")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


# ------------------------------------------------------------------ the report
def _fmt(v, digits=2, unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}f}{unit}"


def metrics_rows(metrics: dict) -> list[tuple[str, str]]:
    """(label, value) pairs of a metrics.json for a human-facing table (mm, %, s)."""
    t = metrics.get("time", {})
    err = metrics.get("error", {})
    rows = []
    if metrics.get("has_ground_truth"):
        rows += [
            ("mean vertex error (ERROR)", _fmt(err.get("mean_mm"), 2, " mm")),
            ("peak of the per-frame mean error", _fmt(err.get("peak_mean_mm"), 2, " mm")),
            ("largest vertex error", _fmt(err.get("max_mm"), 2, " mm")),
            ("mean error at the last frame", _fmt(err.get("last_frame_mean_mm"), 2, " mm")),
        ]
    else:
        rows.append(("vertex error", "n/a (no ground truth)"))
    vol = metrics.get("volume", {})
    mq = metrics.get("mqlt", {})
    eov = metrics.get("eov", {})
    per_cam = eov.get("per_camera_mean_pct") or {}
    eov_rows = [("silhouette overlap error E_ov (mean over frames)", _fmt(eov.get("mean_pct"), 2, " %"))]
    if per_cam:
        cams = ", ".join(f"{c} {_fmt(v, 2, ' %')}" for c, v in per_cam.items())
        eov_rows.append(("E_ov per camera (mean over frames)", cams))
    eov_rows.append(("E_ov worst frame", _fmt(eov.get("max_pct"), 2, " %")))
    if eov.get("truth_max_pct") is not None:
        truth = _fmt(eov["truth_max_pct"], 2, " %")
        eov_rows.append(("E_ov of the true mesh, worst frame (the silhouettes' own share)", truth))
    rows += [
        ("volume change VOLCHG (mean over frames)", _fmt(vol.get("volchg_pct"), 2, " %")),
        ("volume at frame 0", _fmt(vol.get("frame0_l"), 2, " l")),
        ("MQLT (mean over triangles and frames)", _fmt(mq.get("mean"), 4)),
        ("MQLT at frame 0 (baseline)", _fmt(mq.get("frame0"), 4)),
        *eov_rows,
        ("tracking iterations per frame pair", _fmt(metrics.get("iterations", {}).get("mean"), 2)),
        ("TIME per frame pair (track + flow)", _fmt(t.get("seconds_per_frame_pair"), 1, " s")),
        ("TIME: tracking stage part", _fmt(t.get("track_seconds_per_frame_pair"), 1, " s")),
        ("TIME: flow stage part", _fmt(t.get("flow_seconds_per_frame_pair"), 1, " s")),
    ]
    return rows


def _listed(out: Path, path: Path, what: str) -> dict:
    """A manifest entry: ``path`` relative to the report folder ``out`` and what it holds."""
    return {"path": str(Path(path).relative_to(out)), "what": what}


def _check_report_cameras(cameras: dict, wanted) -> None:
    """MeshtrackError naming the first camera of ``wanted`` that the sequence does not have."""
    for c in wanted:
        if c not in cameras:
            from meshtrack.errors import MeshtrackError

            raise MeshtrackError(f"report: camera {c!r} is not in the sequence (cameras: {list(cameras)})")


def _write_metrics(out: Path, files: list, per_frame_csv, metrics: dict, title: str) -> dict:
    """Copy the evaluation's per_frame.csv and metrics.json and plot the former; its columns."""
    shutil.copyfile(per_frame_csv, out / "per_frame.csv")
    files.append(_listed(out, out / "per_frame.csv", "per-frame metrics (copy of the evaluation's)"))
    write_json(out / "metrics.json", metrics)
    files.append(_listed(out, out / "metrics.json", "overall metrics (copy of the evaluation's)"))
    columns = read_per_frame_csv(out / "per_frame.csv")
    plot_per_frame(columns, out / "plots" / "per_frame.png", title=title)
    files.append(_listed(out, out / "plots" / "per_frame.png", "per-frame metrics plot"))
    return columns


def _open_videos(out: Path, cameras: dict, video_cams, params: dict, fps: float, n_frames: int, log):
    """The overlay video (and preview) sinks of each video camera: (videos, previews, video_size)."""
    videos, previews, video_size = {}, {}, {}
    if not params.get("video", True):
        return videos, previews, video_size
    scale = float(params.get("video_scale", 1.0))
    for c in video_cams:
        cam = cameras[c]
        w, h = max(2, int(round(cam.width * scale))), max(2, int(round(cam.height * scale)))
        video_size[c] = (w, h)
        videos[c] = VideoSink(out / "video" / f"{c}.mp4", fps, w, h)
        if log and videos[c].path is None:
            log.warning("report: no video for %s (%s)", c, videos[c].reason)
        if params.get("preview_width", 0):
            previews[c] = PreviewSink(out / "video" / f"{c}_preview.webp", fps, params["preview_width"], n_frames)
    return videos, previews, video_size


def _video_frame(over: np.ndarray, camera: Camera, name: str, t: int, size: tuple[int, int]) -> np.ndarray:
    """The overlay resized to the video's ``size`` (w, h) with the camera and frame written in its corner."""
    import cv2

    v = over.copy()
    if size != (camera.width, camera.height):
        v = cv2.resize(over, size, interpolation=cv2.INTER_AREA)
    s = max(1.0, v.shape[0] / 500)
    cv2.putText(
        v,
        f"{name}  frame {t:06d}",
        (8, 8 + int(14 * s)),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.45 * s,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return v


def _close_videos(out: Path, files: list, videos: dict, previews: dict, fps: float) -> list[dict]:
    """Close every sink, list the files written; the manifest's video rows (with why a video is missing)."""
    video_rows = []
    for c, sink in videos.items():
        path = sink.close()
        if path is not None:
            files.append(
                _listed(out, path, f"overlay video of camera {c} ({sink.codec}, {sink.frames} frames at {fps:g} fps)")
            )
        prev = previews[c].close() if c in previews else None
        if prev is not None:
            files.append(_listed(out, prev, f"animated WebP preview of camera {c}'s overlay video"))
        video_rows.append(
            {
                "camera": c,
                "video": str(path.relative_to(out)) if path else None,
                "preview": str(prev.relative_to(out)) if prev else None,
                "codec": sink.codec,
                "reason": sink.reason if path is None else "",
            }
        )
    return video_rows


def _render_pass(
    out: Path,
    files: list,
    vertices: np.ndarray,
    faces: np.ndarray,
    cameras: dict,
    frame,
    silhouette,
    *,
    panel_frames: list[int],
    panel_cams,
    sinks: tuple[dict, dict, dict],
    up: np.ndarray,
    thickness: int | None,
    nthreads: int,
    progress,
) -> list[dict]:
    """One pass over the sequence: each frame of the video cameras into their sinks, and the
    Fig.-7 panels of the panel frames and cameras written; the manifest's panel rows."""
    videos, previews, video_size = sinks
    panels = []
    render_cams = [c for c in cameras if c in videos or c in panel_cams]
    for t in range(len(vertices)):
        want_panel = t in panel_frames
        cams_now = [c for c in render_cams if c in videos or (want_panel and c in panel_cams)]
        if cams_now:
            scene = MeshScene(vertices[t], faces, nthreads=nthreads)
            vn = vertex_normals(np.asarray(vertices[t], dtype=np.float64), faces)
        for c in cams_now:
            cam = cameras[c]
            r = scene.render(cam)
            img = frame(c, t)
            sil = silhouette(c, t) if silhouette is not None else None
            over = draw_overlay(img, r.mask, sil, thickness)
            if c in videos:
                v = _video_frame(over, cam, c, t, video_size[c])
                videos[c].write(v)
                if c in previews:
                    previews[c].write(v)
            if want_panel and c in panel_cams:
                shaded = shade_mesh(r, vertices[t], faces, cam, up=up, normals=vn)
                p = out / "panels" / f"{t:06d}_{c}.png"
                write_image(p, fig7_panel(img, shaded, over))
                panels.append({"frame": t, "camera": c, "path": str(p.relative_to(out))})
                files.append(
                    _listed(
                        out,
                        p,
                        f"Fig.-7 panel, frame {t}, camera {c}: input | tracked mesh | outline over input "
                        f"({3 * cam.width}x{cam.height})",
                    )
                )
        if progress:
            progress.step()
    return panels


def build_report(
    out: str | Path,
    *,
    title: str,
    vertices: np.ndarray,
    faces: np.ndarray,
    cameras: dict[str, Camera],
    frame: callable,
    fps: float,
    metrics: dict,
    per_frame_csv: str | Path,
    params: dict,
    silhouette: callable | None = None,
    log=None,
    progress_cls=None,
    nthreads: int = 0,
    export_params: dict | None = None,
    gt_vertices: np.ndarray | None = None,
) -> dict:
    """Write a report folder ``out`` (it must not exist or be empty; see README "report").

    vertices (F, V, 3) metres, faces (T, 3); cameras: name -> Camera;
    frame(cam, t) -> (H, W, 3) uint8 input frame; silhouette(cam, t) -> (H, W)
    bool or None (video outline in overlays); metrics: the evaluation's
    metrics.json; per_frame_csv: its per_frame.csv (copied and plotted);
    params: the report config section; export_params: the export section
    (export.write_exports: which formats, glb chunking); progress_cls: e.g.
    ``lambda total, what: Progress(log, total, what)``; gt_vertices (F, V, 3) or None:
    the ground truth, for the player's colour by per-vertex error.

    Returns the manifest (also written as ``manifest.json``): every file with
    what it is.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    F = len(vertices)
    names = list(cameras)
    panel_cams = params.get("cameras") or names
    video_cams = params.get("video_cameras") or names
    _check_report_cameras(cameras, set(panel_cams) | set(video_cams))
    panel_frames = choose_frames(F, params.get("frames"), params.get("panel_count", 4))
    up = mean_up(list(cameras.values()))

    exports = write_exports(
        out,
        vertices,
        faces,
        fps,
        cameras=cameras,
        params=export_params,
        glb_normals=bool(params.get("glb_normals", True)),
        name=title.replace(" ", "_"),
        log=log,
    )
    files: list[dict] = list(exports["files"])
    columns = _write_metrics(out, files, per_frame_csv, metrics, title)
    player = {"available": False, "reason": "off (report.player)", "files": []}
    if params.get("player", True):
        player = write_player(
            out, vertices, faces, cameras, frame, fps, columns, up, params, gt_vertices=gt_vertices, log=log
        )
        files += player["files"]

    sinks = _open_videos(out, cameras, video_cams, params, fps, F, log)
    panels = _render_pass(
        out,
        files,
        vertices,
        faces,
        cameras,
        frame,
        silhouette,
        panel_frames=panel_frames,
        panel_cams=panel_cams,
        sinks=sinks,
        up=up,
        thickness=int(params.get("contour_px", 0)) or None,
        nthreads=nthreads,
        progress=progress_cls(F, "frame") if progress_cls else None,
    )
    video_rows = _close_videos(out, files, sinks[0], sinks[1], fps)

    manifest = {
        "title": title,
        "frames": F,
        "vertices": int(vertices.shape[1]),
        "faces": int(len(faces)),
        "fps": fps,
        "panel_frames": panel_frames,
        "panels": panels,
        "videos": video_rows,
        "glb": exports["glb"],
        "exports": {k: v for k, v in exports.items() if k != "files"},
        "player": {k: v for k, v in player.items() if k != "files"},
        "files": files,
    }
    write_index_html(out / "index.html", manifest, metrics)
    files.append(_listed(out, out / "index.html", "this report's page"))
    write_json(out / "manifest.json", manifest)
    return manifest


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#1c1c22;color:#eee;padding:18px 28px}header h1{margin:0 0 4px 0;font-size:22px}
header p{margin:0;color:#aab}main{padding:8px 28px 40px 28px;max-width:1500px}
h2{margin-top:30px;border-bottom:1px solid #ddd;padding-bottom:4px}
table{border-collapse:collapse;font-size:14px}td,th{padding:4px 12px;border-bottom:1px solid #e4e4e4;text-align:left}
td.v{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:14px 0 22px 0}figure img{max-width:100%;border:1px solid #ccc;background:#fff}
figcaption{font-size:13px;color:#555;margin-top:4px}
.grid{display:flex;flex-wrap:wrap;gap:14px}.grid figure{margin:0}
.legend span{display:inline-block;width:14px;height:4px;margin:0 4px 3px 10px;vertical-align:middle}
code{background:#eee;padding:1px 4px;border-radius:3px}
"""


def downloads_html(manifest: dict) -> str:
    """The report page's list of export files, with how to open each (README "Opening the exports")."""
    e = html.escape
    ex = manifest.get("exports") or {}
    formats = ex.get("formats", [])
    items = []
    g = manifest.get("glb")
    if g:
        how = (
            "open in Blender (File &gt; Import &gt; glTF 2.0 (.glb/.gltf): the frames are shape keys driven "
            "by an action) or any three.js / glTF viewer"
        )
        if g["mode"] == "single":
            items.append(
                f"<a href='tracked.glb'>tracked.glb</a>: animated glTF 2.0 ({g['vertices']} vertices, "
                f"{g['faces']} triangles, {g['targets']} morph targets, {manifest['fps']:g} fps, Y up, "
                f"metres); {how}."
            )
        else:
            links = ", ".join(f"<a href='{e(c['path'])}'>{c['first']}-{c['last']}</a>" for c in g["chunks"])
            items.append(
                f"glb/: the animated glTF 2.0 split into {len(g['chunks'])} files (frames {links}), "
                f"{e(g['choice'])}; {how}."
            )
    if "npz" in formats:
        items.append(
            f"<a href='tracked.npz'>tracked.npz</a>: <code>vertices</code> ({manifest['frames']}, "
            f"{manifest['vertices']}, 3) float32 world positions in metres, <code>faces</code> "
            f"({manifest['faces']}, 3) int32, <code>fps</code>, <code>frames</code>."
        )
    if "ply" in formats:
        items.append(
            "<a href='meshes/'>meshes/</a>: one PLY per frame (<code>000000.ply</code> ...), the scan's "
            "vertex order, metres."
        )
    caches = [f"<a href='tracked.{k}'>tracked.{k}</a>" for k in ("pc2", "mdd") if k in formats]
    if caches:
        items.append(
            f"{' and '.join(caches)} with <a href='tracked.obj'>tracked.obj</a>: point caches of every "
            "vertex in every frame and the mesh they play on (Y up, metres). Blender: File &gt; Import "
            "&gt; Wavefront (.obj) with the default axes, then Add Modifier &gt; Deform &gt; Mesh Cache "
            "on it, pick the file, Frame Start 1 for a scene starting at frame 1."
        )
    if "usd" in formats:
        n = len((ex.get("usd") or {}).get("cameras", {}))
        items.append(
            f"<a href='tracked.usdc'>tracked.usdc</a>: USD stage, the mesh time-sampled at "
            f"{manifest['fps']:g} fps and the {n} capture cameras with their intrinsics (Y up, metres); "
            "Blender: File &gt; Import &gt; Universal Scene Description (.usd*)."
        )
    items.append(
        "<a href='per_frame.csv'>per_frame.csv</a>, <a href='metrics.json'>metrics.json</a>: the "
        "evaluation (units in the column names)."
    )
    return "<ul>" + "".join(f"<li>{i}</li>" for i in items) + "</ul>"


def write_index_html(path: str | Path, manifest: dict, metrics: dict) -> None:
    """The report's page: metrics table, plots, panels, videos, downloads (relative links)."""
    e = html.escape
    seq, method, variant = metrics.get("sequence", ""), metrics.get("method", ""), metrics.get("variant", "")
    rows = "".join(f"<tr><td>{e(k)}</td><td class='v'>{e(v)}</td></tr>" for k, v in metrics_rows(metrics))
    legend = (
        f"<p class='legend'>Outlines: <span style='background:rgb{CONTOUR_RGB}'></span>tracked mesh"
        f"<span style='background:rgb{SILHOUETTE_RGB}'></span>video silhouette (where shown). "
        "Where the two lines part, the mesh is off the subject.</p>"
    )
    panels = "".join(
        f"<figure><a href='{e(p['path'])}'><img src='{e(p['path'])}' loading='lazy' "
        f"alt='frame {p['frame']} camera {e(p['camera'])}'></a>"
        f"<figcaption>Frame {p['frame']}, camera {e(p['camera'])}: the input frame (left), the tracked "
        f"scan rendered from the same camera (middle), the tracked mesh's outline over the input "
        f"(right).</figcaption></figure>"
        for p in manifest["panels"]
    )
    vids = []
    for v in manifest["videos"]:
        if v["video"] is None:
            vids.append(f"<p>Camera {e(v['camera'])}: no video could be written ({e(v['reason'])}).</p>")
            continue
        prev = (
            f"<a href='{e(v['video'])}'><img src='{e(v['preview'])}' alt='overlay of {e(v['camera'])}'></a>"
            if v["preview"]
            else ""
        )
        vids.append(
            f"<figure>{prev}<figcaption>Camera {e(v['camera'])}: "
            f"<a href='{e(v['video'])}'>{e(v['video'])}</a> ({e(v['codec'] or '')}; "
            f"plays in VLC, QuickTime, mpv; the picture is a small inline preview)</figcaption></figure>"
        )
    downloads = downloads_html(manifest)
    gt_note = (
        ""
        if metrics.get("has_ground_truth")
        else "<p>This sequence has no ground truth: the silhouette overlap error E_ov is the quality "
        "signal (the share of silhouette pixels where the rendered mesh and the video silhouette "
        "disagree, summed over cameras).</p>"
    )
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(manifest["title"])}</title>
<meta name="viewport" content="width=device-width, initial-scale=1"><style>{_CSS}{PLAYER_CSS}</style></head>
<body><header><h1>{e(manifest["title"])}</h1>
<p>sequence <b>{e(seq)}</b>, flow method <b>{e(method)}</b>, tracking variant <b>{e(variant)}</b>:
{manifest["frames"]} frames, {manifest["vertices"]} vertices, {manifest["faces"]} triangles</p></header>
<main>
<h2>3D player</h2>{player_html(manifest.get("player") or {})}
<h2>Metrics</h2>{gt_note}<table>{rows}</table>
<p style="font-size:13px;color:#555">ERROR: vertex position error against ground truth, averaged over all
vertices and frames. VOLCHG: |V(t) - V(0)| / V(0) averaged over frames (holes capped). MQLT: Frobenius aspect
ratio minus 1 (0 for an equilateral triangle), averaged over triangles and frames; frame 0 is the scan's own
baseline. TIME: seconds per frame pair, the tracking stage plus the flow stage of this method.</p>
<h2>Per frame</h2><figure><img src="plots/per_frame.png" alt="per-frame metrics">
<figcaption>Per-frame metrics (<a href="per_frame.csv">per_frame.csv</a>).</figcaption></figure>
<h2>Input and result side by side</h2>{legend}<div>{panels}</div>
<h2>Overlay videos</h2>{legend}<div class="grid">{"".join(vids) or "<p>Videos are off (report.video).</p>"}</div>
<h2>Downloads</h2>{downloads}
</main></body></html>
"""
    with atomic_path(path) as tmp:
        tmp.write_text(doc, encoding="utf-8")
