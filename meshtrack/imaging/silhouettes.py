"""Silhouettes by colour-based background subtraction against a clean plate.

The colour model is Horprasert et al.'s (ICCV'99 FRAME-RATE workshop): each
pixel's colour ``I`` is compared with the plate's ``E`` by splitting the
difference into a *brightness distortion* along E and a *chromaticity
distortion* across it,

    alpha = (I . E) / (E . E)          brightness ratio (1: as bright as the plate)
    cd    = |I - alpha E|              distance from the plate colour's line (0-255 units)
    beta  = (alpha - 1) |E|            signed brightness difference along E (0-255 units)

For sensor noise of standard deviation sigma per channel, ``cd`` of a
background pixel is Rayleigh(sigma) and ``beta`` is N(0, sigma^2), whatever
the plate's brightness; a (soft) shadow scales I by a factor in (0, 1) and so
changes alpha but not cd. A pixel is confidently foreground when

    cd > tau_cd                                     (another chromaticity), or
    beta > tau_b and alpha > highlight_max_brightness   (brighter than the plate), or
    alpha < shadow_min_brightness and -beta > tau_b     (darker than any shadow),

and, by hysteresis (as in Canny's edge linking), a pixel with weaker evidence
counts when it is connected to confident foreground: ``cd > tau_cd_weak`` or
``alpha < shadow_weak_brightness`` (darker than most shadows). This recovers
subject regions whose colour is close to the plate's (skin against a brown
wall, dark trousers against a dark floor) without taking isolated noise or
detached shadows.

The thresholds adapt to each camera: the distributions of cd and beta over a
frame are dominated by background pixels, so their histogram modes and the
half width of the peak on its upper side (normalised so that it equals sigma
for pure Gaussian noise) give ``tau = mode + k * spread`` (``k_chroma``,
``k_chroma_weak``, ``k_brightness``), floored at ``min_threshold``;
``threshold_chroma`` and ``threshold_brightness`` override the estimates. A
modal difference far above sensor noise (``max_background_difference``) means
the plate does not fit the frames: an error naming the camera. The raw mask is
then cleaned: a median filter against speckle, an optional closing, connected
components smaller than a fraction of the largest dropped, and holes smaller
than a fraction of the subject filled (large holes are real gaps, e.g. between
an arm and the body). Finally a silhouette that is (nearly) empty or covers
(nearly) the whole image is an error naming the camera and frame.

Lighting that changes over a take (auto exposure, white balance, clouds, a
light turning) is compensated per frame before the test: the plate is scaled
to the frame's light by a per-channel gain or a smooth gain field fitted on
confidently background pixels (:func:`compensate_plate`,
``lighting_compensation``). JPEG frames (``match_jpeg``): the plate is encoded
like the camera's frames, the thresholds cover JPEG's heavy-tailed residuals,
and the outline is refined against the subject's chroma spilling into the
background (:func:`jpeg_like`, :func:`refine_boundary`).

Everything is vectorised per image (float32 numpy and OpenCV).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from meshtrack.defaults import with_defaults
from meshtrack.errors import MeshtrackError

DEFAULTS = {
    "source": "auto",
    "k_chroma": 4.0,
    "k_brightness": 4.0,
    "k_chroma_weak": 2.0,
    "threshold_chroma": None,
    "threshold_brightness": None,
    "min_threshold": 4.0,
    "shadow_min_brightness": 0.45,
    "shadow_weak_brightness": 0.6,
    "highlight_max_brightness": 1.0,
    "estimate_frames": 5,
    "median_size": 0,
    "close_radius": 0,
    "keep_component_fraction": 0.02,
    "fill_holes_fraction": 0.01,
    "min_area_fraction": 0.0005,
    "max_area_fraction": 0.9,
    "max_background_difference": 20.0,
    "lighting_compensation": "field",
    "compensation_scale": 0.05,
    "match_jpeg": True,
}

# Half width of the peak on its upper side at half height, in units of sigma:
# Rayleigh(sigma) (the chromaticity distortion of 2D Gaussian noise) and N(0, sigma^2).
_RAYLEIGH_HWHM = 0.9316
_GAUSS_HWHM = 1.1774
_BIN = 0.25  # histogram bin width, 0-255 intensity units


@dataclass
class Thresholds:
    """A camera's decision thresholds (0-255 intensity units) and the noise figures behind them."""

    chroma: float
    brightness: float
    chroma_weak: float = float("inf")
    shadow_weak: float = 0.0
    darkest_shadow: float = float("nan")
    chroma_mode: float = float("nan")
    chroma_spread: float = float("nan")
    brightness_mode: float = float("nan")
    brightness_spread: float = float("nan")
    estimated: bool = True

    def to_dict(self) -> dict:
        return asdict(self)


def distortions(image: np.ndarray, plate: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Brightness ratio alpha, chromaticity distortion cd and brightness difference beta.

    image, plate (H, W, 3) uint8 or float; returns three (H, W) float32 arrays.
    """
    I = np.asarray(image, dtype=np.float32)
    E = np.asarray(plate, dtype=np.float32)
    if I.shape != E.shape or I.ndim != 3 or I.shape[2] != 3:
        raise ValueError(f"image {I.shape} and plate {E.shape} must both be (H, W, 3)")
    D = I - E
    ones = np.ones((1, 3), np.float32)  # cv2.transform sums the channels (faster than einsum)
    ee = np.maximum(cv2.transform(E * E, ones), 1.0)
    de = cv2.transform(D * E, ones)
    dd = cv2.transform(D * D, ones)
    beta = de / np.sqrt(ee)
    alpha = 1.0 + de / ee
    # |I - alpha E|^2 = |D|^2 - (D.E)^2 / |E|^2 (difference form: no cancellation of large terms)
    cd = np.sqrt(np.maximum(dd - beta * beta, 0.0))
    return alpha, cd, beta


def _gain_field(I: np.ndarray, E: np.ndarray, w: np.ndarray, scale: float) -> np.ndarray:
    """Per-channel gain (H, W, 3) with I ~ gain * E on the pixels ``w``: a weighted least-squares
    fit in a Gaussian window of sigma ``scale`` pixels (normalised convolution, computed on a
    grid coarser by up to scale / 4 and interpolated back). Where the window holds no weighted
    pixel the gain tends to 1."""
    H, W = w.shape
    f = max(1, int(scale // 4))
    wf = w.astype(np.float32)[..., None]
    EE = E * E
    size = (max(1, W // f), max(1, H // f))
    sig = max(scale / f, 0.5)
    # three-channel planes (OpenCV's area resize takes at most 4 channels)
    small = np.concatenate(
        [
            cv2.GaussianBlur(
                cv2.resize(a, size, interpolation=cv2.INTER_AREA) if f > 1 else a,
                (0, 0),
                sig,
                borderType=cv2.BORDER_REFLECT,
            )
            for a in (wf * I * E, wf * EE, EE)
        ],
        axis=2,
    )  # (h, w, 9)
    eps = 0.02  # prior weight pulling the gain to 1 where no background pixel is near
    g = (small[..., 0:3] + eps * small[..., 6:9]) / np.maximum(small[..., 3:6] + eps * small[..., 6:9], 1e-6)
    if f > 1:
        g = cv2.resize(g, (W, H), interpolation=cv2.INTER_LINEAR)
    return np.clip(g, 0.25, 4.0).astype(np.float32)


def compensate_plate(
    image: np.ndarray, plate: np.ndarray, params: dict | None = None, thr: Thresholds | None = None
) -> np.ndarray:
    """The plate under this frame's light (H, W, 3) float32: photometric compensation of a
    global lighting change (exposure, white balance, a light turning) since the plate was shot.

    ``lighting_compensation``: ``none`` returns the plate; ``gain`` scales each channel by
    one gain; ``field`` by a smooth gain field (Gaussian window of ``compensation_scale``
    times the image size), for light that changes differently across the view. The gains are
    fitted (least squares, I ~ gain * E) on confidently background pixels, found robustly:
    first a per-channel median of frame / plate ratios over the unsaturated pixels (most of a
    frame is background), then the pixels whose chromaticity distortion against the scaled
    plate is small (a brightness change leaves it unchanged) and whose brightness ratio is
    plausible, eroded by a pixel; twice more, dropping those the fitted plate does not
    explain in brightness either (shadows, subject parts of the plate's colour). ``thr``
    (the camera's thresholds) sets those tolerances; without it (while estimating them)
    they come from the frame's own median distortions. With too few such pixels (a plate
    that does not fit the frame at all) the plate is returned unchanged.
    """
    p = with_defaults(DEFAULTS, params)
    mode = p["lighting_compensation"]
    if mode not in ("none", "gain", "field"):
        raise MeshtrackError(f"silhouettes.lighting_compensation must be none, gain or field, got {mode!r}")
    E = np.asarray(plate, dtype=np.float32)
    if mode == "none":
        return E
    I = np.asarray(image, dtype=np.float32)
    valid = (E.min(axis=2) > 8.0) & (E.max(axis=2) < 250.0) & (I.max(axis=2) < 250.0)
    if np.count_nonzero(valid) < 0.05 * valid.size:
        return E
    Iv, Ev = I[valid], E[valid]
    step = max(1, len(Iv) // 200_000)  # the median of a regular subsample: as robust, faster
    g0 = np.median(Iv[::step] / Ev[::step], axis=0).astype(np.float32)  # (3,)
    E1 = E * g0
    alpha, cd, beta = distortions(I, E1)
    cdv = cd[valid]
    cap = (
        float(thr.chroma)
        if thr is not None
        else min(max(3.0 * float(np.median(cdv)), float(p["min_threshold"])), float(p["max_background_difference"]))
    )
    bg = valid & (cd < cap) & (alpha > 0.5) & (alpha < 2.0)
    k3 = np.ones((3, 3), np.uint8)
    scale = float(p["compensation_scale"]) * max(E.shape[:2])
    gain = np.ones(3, np.float32)
    for _ in range(3):
        bg = cv2.erode(bg.astype(np.uint8), k3, borderType=cv2.BORDER_REPLICATE) > 0
        if np.count_nonzero(bg) < 0.05 * bg.size:
            return E1 if _ else E
        if mode == "gain":
            Ib, Eb = I[bg], E1[bg]
            gain = (np.einsum("nc,nc->c", Ib, Eb) / np.maximum(np.einsum("nc,nc->c", Eb, Eb), 1e-6)).astype(np.float32)
        else:
            gain = _gain_field(I, E1, bg, scale)
        _, cd, beta = distortions(I, E1 * gain)
        tb = (
            float(thr.brightness)
            if thr is not None
            else max(3.0 * 1.4826 * float(np.median(np.abs(beta[bg]))), float(p["min_threshold"]))
        )
        bg = valid & (cd < cap) & (np.abs(beta) < 2.0 * tb)  # loose: a field still catching up is not an outlier
    return E1 * gain


def _peak(values: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Mode of ``values`` and the half width of its peak on the upper side (same units)."""
    n = int(round((hi - lo) / _BIN))
    idx = ((values.ravel() - lo) * (1.0 / _BIN)).astype(np.int64)
    idx = idx[(idx >= 0) & (idx < n)]
    hist = np.bincount(idx, minlength=n).astype(np.float64)
    hist = np.convolve(hist, np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0, mode="same")
    m = int(np.argmax(hist))
    half = hist[m] / 2.0
    above = np.flatnonzero(hist[m:] < half)
    j = m + (int(above[0]) if len(above) else n - 1 - m)
    # linear interpolation of the half-height crossing between bins j-1 and j
    if j > m:
        h0, h1 = hist[j - 1], hist[j]
        frac = (h0 - half) / (h0 - h1) if h0 != h1 else 0.0
        x_half = (j - 1 + frac) * _BIN
    else:
        x_half = _BIN
    mode = lo + (m + 0.5) * _BIN
    return mode, max(lo + x_half + 0.5 * _BIN - mode, _BIN / 2.0)


def _strong(alpha, cd, beta, chroma: float, brightness: float, p: dict) -> np.ndarray:
    fg = cd > chroma
    fg |= (beta > brightness) & (alpha > float(p["highlight_max_brightness"]))
    fg |= (alpha < float(p["shadow_min_brightness"])) & (-beta > brightness)
    return fg


def _darkest_shadow(alpha, cd, beta, thr: Thresholds, p: dict) -> float | None:
    """Brightness ratio of the darkest shadows away from the subject (1st percentile), or None.

    Pixels beyond a band around the confident foreground (3 % of the image
    size) that keep the plate's chromaticity but are significantly darker are
    shadows (or nothing); with fewer than 50 of them no shadow was seen.
    """
    strong = _strong(alpha, cd, beta, thr.chroma, thr.brightness, p).astype(np.uint8)
    r = max(3, int(round(0.03 * max(strong.shape))))
    near = cv2.dilate(strong, _disk(r)) > 0
    cand = ~near & (cd < thr.chroma_weak) & (-beta > thr.brightness) & (alpha > 0.02)
    if np.count_nonzero(cand) < 50:
        return None
    return float(np.percentile(alpha[cand], 1.0))


def jpeg_like(plate: np.ndarray, reference) -> np.ndarray:
    """``plate`` (H, W, 3) uint8 RGB encoded as the JPEG file ``reference`` was (its quantisation
    tables and chroma subsampling) and decoded as the frames are (OpenCV): the plate then carries
    the same chroma blur and block artefacts as the background of those frames."""
    import io

    from PIL import Image, JpegImagePlugin

    try:
        with Image.open(reference) as im:
            tables, sampling = im.quantization, JpegImagePlugin.get_sampling(im)
    except (OSError, AttributeError) as exc:
        raise MeshtrackError(f"{reference}: cannot read its JPEG quantisation tables ({exc})") from None
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(plate, dtype=np.uint8)).save(
        buf, "JPEG", qtables=tables, subsampling=sampling if sampling >= 0 else 0
    )
    out = cv2.imdecode(np.frombuffer(buf.getvalue(), np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(out, cv2.COLOR_BGR2RGB)


def _tail_spreads(dist, thr: Thresholds, p: dict) -> tuple[float, float]:
    """Noise spreads of cd and beta from the 95th percentiles over pixels away from the
    confident foreground, in Gaussian sigma units (Rayleigh: 2.448 sigma, |N|: 1.960 sigma).
    For lossy frames, whose residuals are peaked at 0 with heavy tails, where the half width
    of the peak underestimates them."""
    cds, bs = [], []
    for alpha, cd, beta in dist:
        strong = _strong(alpha, cd, beta, thr.chroma, thr.brightness, p).astype(np.uint8)
        r = max(3, int(round(0.03 * max(strong.shape))))
        far = cv2.dilate(strong, _disk(r)) == 0
        if np.count_nonzero(far) > 100:
            cds.append(np.percentile(cd[far], 99.0) / 3.035)
            bs.append(np.percentile(np.abs(beta[far]), 99.0) / 2.576)
    return (float(np.median(cds)), float(np.median(bs))) if cds else (thr.chroma_spread, thr.brightness_spread)


def estimate_thresholds(
    images: list[np.ndarray], plate: np.ndarray, params: dict | None = None, lossy: bool = False
) -> Thresholds:
    """Per-camera thresholds from the distortion distributions of some of its frames.

    The per-frame modes and spreads are combined by their medians. Config
    overrides (``threshold_chroma``, ``threshold_brightness``) win over estimates.
    The weak darkness threshold (``shadow_weak_brightness``) is lowered below
    the darkest shadow seen away from the subject, so hysteresis never grows
    the silhouette into a shadow. ``lossy`` (JPEG frames): the spreads are at least those of
    the distortions' 95th percentiles away from the subject (:func:`_tail_spreads`).
    """
    p = with_defaults(DEFAULTS, params)
    cm, cs, bm, bs = [], [], [], []
    dist = [distortions(img, compensate_plate(img, plate, p)) for img in images]
    for _, cd, beta in dist:
        m, hw = _peak(cd, 0.0, 128.0)
        cm.append(m)
        cs.append(hw / _RAYLEIGH_HWHM)
        m, hw = _peak(beta, -64.0, 64.0)
        bm.append(m)
        bs.append(hw / _GAUSS_HWHM)
    cmode, cspread = float(np.median(cm)), float(np.median(cs))
    bmode, bspread = float(np.median(bm)), float(np.median(bs))
    floor = float(p["min_threshold"])
    if lossy:
        first = Thresholds(
            chroma=max(floor, cmode + float(p["k_chroma"]) * cspread),
            brightness=max(floor, abs(bmode) + float(p["k_brightness"]) * bspread),
            chroma_spread=cspread,
            brightness_spread=bspread,
        )
        tc_s, tb_s = _tail_spreads(dist, first, p)
        cspread, bspread = max(cspread, tc_s), max(bspread, tb_s)
    tc = max(floor, cmode + float(p["k_chroma"]) * cspread)
    tb = max(floor, abs(bmode) + float(p["k_brightness"]) * bspread)
    est = p["threshold_chroma"] is None and p["threshold_brightness"] is None
    if p["threshold_chroma"] is not None:
        tc = float(p["threshold_chroma"])
    if p["threshold_brightness"] is not None:
        tb = float(p["threshold_brightness"])
    kw = p["k_chroma_weak"]
    tw = tc if kw is None else min(tc, max(floor, cmode + float(kw) * cspread))
    thr = Thresholds(
        chroma=tc,
        brightness=tb,
        chroma_weak=tw,
        chroma_mode=cmode,
        chroma_spread=cspread,
        brightness_mode=bmode,
        brightness_spread=bspread,
        estimated=est,
    )
    sw = p["shadow_weak_brightness"]
    if sw is not None:
        smin = float(p["shadow_min_brightness"])
        dark = [d for d in (_darkest_shadow(a, c, b, thr, p) for a, c, b in dist) if d is not None]
        thr.darkest_shadow = min(dark) if dark else float("nan")
        thr.shadow_weak = max(smin, min(float(sw), thr.darkest_shadow - 0.03)) if dark else float(sw)
    return thr


def raw_foreground(image: np.ndarray, plate: np.ndarray, thr: Thresholds, params: dict | None = None) -> np.ndarray:
    """(H, W) bool per-pixel decision (with hysteresis), before any clean-up."""
    p = with_defaults(DEFAULTS, params)
    alpha, cd, beta = distortions(image, plate)
    fg = _strong(alpha, cd, beta, thr.chroma, thr.brightness, p)
    weak = cd > thr.chroma_weak if thr.chroma_weak < thr.chroma else np.zeros_like(fg)
    if thr.shadow_weak > float(p["shadow_min_brightness"]):
        weak |= (alpha < thr.shadow_weak) & (-beta > thr.brightness)
    if weak.any():
        # hysteresis: weak evidence counts where it touches confident foreground
        n, labels = cv2.connectedComponents((weak | fg).astype(np.uint8), connectivity=8)
        keep = np.zeros(n, dtype=bool)
        keep[np.unique(labels[fg])] = True
        keep[0] = False
        fg = keep[labels]
    return fg


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def clean_mask(raw: np.ndarray, params: dict | None = None) -> np.ndarray:
    """Median filter, closing, large components kept, small holes filled: (H, W) bool."""
    p = with_defaults(DEFAULTS, params)
    m = raw.astype(np.uint8) * 255
    k = int(p["median_size"])
    if k >= 3:
        m = cv2.medianBlur(m, k if k % 2 else k + 1)
    r = int(p["close_radius"])
    if r > 0:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _disk(r), borderType=cv2.BORDER_REPLICATE)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n <= 1:
        return np.zeros(raw.shape, dtype=bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.zeros(n, dtype=bool)
    keep[1:] = areas >= float(p["keep_component_fraction"]) * areas.max()
    mask = keep[labels]
    fill = float(p["fill_holes_fraction"])
    if fill > 0:
        inv = (~mask).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
        if n > 1:
            H, W = mask.shape
            x, y = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
            w, h = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
            border = (x == 0) | (y == 0) | (x + w == W) | (y + h == H)
            small = stats[:, cv2.CC_STAT_AREA] <= fill * max(int(mask.sum()), 1)
            hole = ~border & small
            hole[0] = False
            mask |= hole[labels]
    return mask


def check_mask(mask: np.ndarray, camera: str, frame: int, params: dict | None = None, where: str = "") -> None:
    """Raise MeshtrackError if a silhouette is (nearly) empty or covers (nearly) the whole image."""
    p = with_defaults(DEFAULTS, params)
    frac = float(mask.mean())
    tag = f"camera {camera}, frame {frame:06d}{' (' + where + ')' if where else ''}"
    if frac < float(p["min_area_fraction"]):
        raise MeshtrackError(
            f"silhouette of {tag} is empty ({frac:.2%} of the image, under "
            f"silhouettes.min_area_fraction = {p['min_area_fraction']}): the subject is not in this "
            "view, or the frame equals its background plate, or the thresholds are too high "
            "(silhouettes.threshold_chroma / threshold_brightness)"
        )
    if frac > float(p["max_area_fraction"]):
        raise MeshtrackError(
            f"silhouette of {tag} covers {frac:.1%} of the image (over silhouettes.max_area_fraction = "
            f"{p['max_area_fraction']}): the background plate likely does not belong to this camera "
            "or the lighting changed (exposure, white balance), or the thresholds are too low"
        )


def check_plate(thr: Thresholds, camera: str, params: dict | None = None, plate_path=None) -> None:
    """Raise MeshtrackError if a camera's frames differ from its plate almost everywhere.

    Most of a frame is background, so the typical (modal) difference between
    frame and plate is sensor noise, a few units; tens of units mean the plate
    does not fit the frames.
    """
    p = with_defaults(DEFAULTS, params)
    worst = max(thr.chroma_mode, abs(thr.brightness_mode))
    if worst > float(p["max_background_difference"]):
        where = f" ({plate_path})" if plate_path else ""
        raise MeshtrackError(
            f"camera {camera}: its frames differ from its background plate{where} almost everywhere "
            f"(typical colour difference {worst:.1f} of 255, over silhouettes.max_background_difference "
            f"= {p['max_background_difference']}; sensor noise gives a few units): the silhouette would "
            "cover the whole image. The plate likely does not belong to this camera, or the camera "
            "moved, or the lighting or exposure changed since the plate was taken"
        )


def refine_boundary(image: np.ndarray, plate: np.ndarray, mask: np.ndarray, radius: int = 2) -> np.ndarray:
    """``mask`` with its outer band (``radius`` pixels inside its outline) decided by colour:
    a band pixel stays subject when it is closer to the mean colour of the subject's core
    pixels around it (a (2 radius + 3)^2 window) than to the plate. Lossy frames spill the
    subject's chroma a chroma sample or two into the background (JPEG's chroma subsampling and
    block ringing), past any threshold; a spilled pixel is still more like the plate."""
    core = cv2.erode(mask.astype(np.uint8), _disk(radius)) > 0
    band = mask & ~core
    F = np.asarray(image, dtype=np.float32)
    w = core.astype(np.float32)
    win = (2 * radius + 3, 2 * radius + 3)
    den = cv2.blur(w, win)
    subject = cv2.blur(F * w[..., None], win) / np.maximum(den, 1e-6)[..., None]
    closer = np.linalg.norm(F - subject, axis=2) < np.linalg.norm(F - np.asarray(plate, np.float32), axis=2)
    return core | (band & (closer | (den < 1e-3)))


def silhouette(
    image: np.ndarray, plate: np.ndarray, thr: Thresholds, params: dict | None = None, lossy: bool = False
) -> np.ndarray:
    """The cleaned silhouette (H, W) bool of one frame, against the plate compensated for
    the frame's lighting (:func:`compensate_plate`); ``lossy`` (JPEG frames, with
    ``match_jpeg``): its outline refined against chroma spill (:func:`refine_boundary`)."""
    plate = compensate_plate(image, plate, params, thr)
    m = clean_mask(raw_foreground(image, plate, thr, params), params)
    if lossy and with_defaults(DEFAULTS, params)["match_jpeg"]:
        m = clean_mask(refine_boundary(image, plate, m), params)
    return m


def sample_frames(n_frames: int, count: int) -> list[int]:
    """Up to ``count`` frame indices spread evenly over the sequence (always frame 0)."""
    count = max(1, min(int(count), n_frames))
    return sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, count)})


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two masks (1 when both are empty)."""
    u = np.count_nonzero(a | b)
    return 1.0 if u == 0 else np.count_nonzero(a & b) / u


def use_dataset_silhouettes(ds, params: dict | None = None) -> bool:
    """Whether the stage takes the dataset's own silhouettes (``source``) or subtracts."""
    from meshtrack.errors import DatasetError

    src = with_defaults(DEFAULTS, params)["source"]
    if src == "dataset":
        if not ds.has_silhouettes:
            raise DatasetError(
                ds.root / "silhouettes", "silhouettes.source is 'dataset' but the dataset ships no silhouettes/ folder"
            )
        return True
    if src == "background":
        return False
    if src != "auto":
        raise MeshtrackError(f"silhouettes.source must be auto, background or dataset, got {src!r}")
    return ds.has_silhouettes


class CameraSilhouettes:
    """The silhouettes of one camera of a :class:`~meshtrack.data.dataset.Dataset`.

    ``params['source']``: ``auto`` takes the dataset's own silhouettes/ when it
    ships them and subtracts the background otherwise; ``background`` always
    subtracts; ``dataset`` requires the shipped silhouettes. When subtracting,
    the camera's thresholds are estimated once, from ``estimate_frames``
    frames spread over the sequence (``thresholds``). Calling the object with
    a frame index returns its checked silhouette (H, W) bool.

        sil = CameraSilhouettes(ds, "cam00", params)
        mask = sil(0)
    """

    def __init__(self, ds, camera: str, params: dict | None = None):
        from meshtrack.errors import DatasetError

        self.ds, self.camera = ds, camera
        self.params = with_defaults(DEFAULTS, params)
        self.from_dataset = use_dataset_silhouettes(ds, self.params)
        self.thresholds: Thresholds | None = None
        self.plate = None
        self.lossy = False
        if not self.from_dataset:
            self.plate = ds.background(camera)
            if self.plate is None:
                raise DatasetError(
                    ds.root / "background" / f"{camera}.png",
                    "background plate is missing: background subtraction needs it "
                    "(or ship silhouettes/ and set silhouettes.source to auto or dataset)",
                )
            first = ds.frame_path(camera, 0)
            self.lossy = first.suffix.lower() in (".jpg", ".jpeg")
            if self.lossy and self.params["match_jpeg"]:
                self.plate = jpeg_like(self.plate, first)
            frames = sample_frames(ds.num_frames, self.params["estimate_frames"])
            self.thresholds = estimate_thresholds(
                [ds.frame(camera, t) for t in frames],
                self.plate,
                self.params,
                lossy=self.lossy and self.params["match_jpeg"],
            )
            check_plate(self.thresholds, camera, self.params, ds.background_path(camera))

    def __call__(self, t: int) -> np.ndarray:
        if self.from_dataset:
            m = self.ds.silhouette(self.camera, t)
            check_mask(m, self.camera, t, self.params, where=str(self.ds.root / "silhouettes"))
            return m
        m = silhouette(self.ds.frame(self.camera, t), self.plate, self.thresholds, self.params, self.lossy)
        check_mask(m, self.camera, t, self.params)
        return m
