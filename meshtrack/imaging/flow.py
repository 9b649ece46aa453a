"""Dense optical flow: the paper's methods and modern alternatives behind one signature.

    flow = compute_flow("brox", img0, img1)               # (H, W, 2) float32
    flow = compute_flow("dis", img0, img1, {"preset": "fast"}, mask=silhouette)

``img0`` and ``img1`` are (H, W, 3) RGB images, uint8 or float 0..255 (the
dataset's frames, or float renderings of the model; (H, W) grey is accepted
too). ``flow[j, i] = (u, v)`` carries the pixel centre (i + 0.5, j + 0.5) of
``img0`` to (i + 0.5 + u, j + 0.5 + v) in ``img1`` (DATASET.md, "Flow fields").

``METHODS`` maps each method's name to a :class:`FlowMethod`: the function, its
default parameters (the same defaults as ``flow.<method>`` in
config/schema.yaml, checked by the tests), and whether it reads colour or grey:

=========  ======  ==============================================================
name       input   what it is
=========  ======  ==============================================================
brox       grey    Brox et al. 2004 model: coarse-to-fine warping pyramid around
                   OpenCV's VariationalRefinement (brightness + gradient
                   constancy, Charbonnier penalties, SOR), alpha/gamma/delta,
                   scale factor and iterations tunable (the paper's "BR")
deepflow   grey    cv2.optflow DeepFlow: the same scheme with fixed parameters
                   (OpenCV's DeepFlow has no DeepMatching step)
ba         grey    our own numpy implementation of Black & Anandan's robust model
                   (Lorentzian data and smoothness penalties, graduated
                   non-convexity, coarse-to-fine warping, IRLS + red-black SOR);
                   a stand-in for the paper's "BA", not the authors' code
lk         grey    dense pyramidal Lucas-Kanade: cv2.calcOpticalFlowPyrLK at every
                   pixel centre (the paper's local "LK"); NaN where LK fails
dis        grey    cv2 DIS (Kroeger et al. 2016), a preset plus overrides
farneback  grey    cv2.calcOpticalFlowFarneback (polynomial expansion)
tvl1       grey    cv2.optflow Dual TV-L1 (Zach et al. 2007)
rlof       colour  cv2.optflow dense RLOF (robust local flow on a grid +
                   edge-aware interpolation); cross-based support needs RGB
=========  ======  ==============================================================

Grey is ITU-R 601 luma of the RGB input, kept as float 0..255 where the method
takes float, rounded to uint8 where it needs 8 bits (dis, lk, rlof).

Masks: with ``mask`` (H, W) bool, flow is needed only inside the mask. Every
method then runs on the mask's bounding box grown by ``margin`` pixels (so it
sees the context it needs for motions up to about ``margin`` pixels), ``lk``
tracks only the mask's pixels, and ``dis`` with ``finest_scale: auto`` sizes its
pyramid by the mask's box (the subject's size in pixels). The returned field holds the flow inside the
mask and NaN everywhere outside it.

Threads: the OpenCV methods use ``cv2.setNumThreads``; the caller sets it (the
flow rule does, from its ``threads``). ``ba`` is numpy and runs on one core.

The module does no file I/O. It also holds the scoring against ground truth
(:func:`flow_error_stats`, :func:`summarize_errors`) and a synthetic test pair
with a known smooth non-rigid flow (:func:`synthetic_pair`) for tests and
benchmarks.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from meshtrack.errors import MeshtrackError
from meshtrack.imaging.sampling import crop_box

MASK_MARGIN = 40
"""Pixels of context around a mask's bounding box (see module docstring)."""

OUTLIER_PX = 3.0
"""End-point error above which a pixel counts as an outlier."""


@dataclass(frozen=True)
class FlowMethod:
    """One registered method.

    ``func(im0, im1, params, mask)`` gets float32 0..255 images, grey (h, w) or
    RGB (h, w, 3) per ``colour``, the full parameter dict, and the (h, w) bool
    mask of the pixels that need flow (or None), and returns (h, w, 2) float32.
    """

    name: str
    func: Callable
    defaults: dict
    colour: bool
    summary: str
    uses_mask: bool = False
    choices: dict = field(default_factory=dict)


# ------------------------------------------------------------------ image preparation
def _as_image(img, what: str) -> np.ndarray:
    """float32 (H, W, 3) or (H, W) 0..255 from uint8 or float input; clear errors."""
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise MeshtrackError(f"optical flow: {what} must be (H, W, 3) RGB or (H, W) grey, got shape {a.shape}")
    if a.dtype == np.uint8:
        return a.astype(np.float32)
    if not np.issubdtype(a.dtype, np.floating):
        raise MeshtrackError(f"optical flow: {what} must be uint8 or float 0..255, got {a.dtype}")
    a = a.astype(np.float32, copy=False)
    if not np.isfinite(a).all():
        raise MeshtrackError(f"optical flow: {what} holds NaN or inf (fill renderings' background first)")
    return a


def _grey(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a if a.ndim == 2 else cv2.cvtColor(a, cv2.COLOR_RGB2GRAY))


def _rgb(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a if a.ndim == 3 else cv2.cvtColor(a, cv2.COLOR_GRAY2RGB))


def _u8(a: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(a), 0, 255).astype(np.uint8)


def _pyramid_sizes(h: int, w: int, factor: float, min_size: int, max_levels: int = 1000) -> list[tuple[int, int]]:
    """(h, w) of every level, finest first, each ``factor`` of the previous, none
    with a side below ``min_size`` (the finest level is always kept)."""
    sizes = [(h, w)]
    while len(sizes) < max_levels:
        ph, pw = sizes[-1]
        nh, nw = int(round(ph * factor)), int(round(pw * factor))
        if min(nh, nw) <= min_size or (nh, nw) == (ph, pw):
            break
        sizes.append((nh, nw))
    return sizes


def _resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resample a flow field to (h, w) and rescale its vectors per axis."""
    h0, w0 = flow.shape[:2]
    h, w = size
    out = cv2.resize(flow, (w, h), interpolation=cv2.INTER_LINEAR)
    out[..., 0] *= w / w0
    out[..., 1] *= h / h0
    return out


def _image_pyramid(a: np.ndarray, sizes, sigma: float) -> list[np.ndarray]:
    """Levels of ``sizes`` (finest first), each from the previous one: Gaussian
    blur of ``sigma`` then linear resampling (sigma 0: DeepFlow's cascade)."""
    out = [a]
    for h, w in sizes[1:]:
        prev = _presmooth(out[-1], sigma)
        out.append(cv2.resize(prev, (w, h), interpolation=cv2.INTER_LINEAR))
    return out


def _presmooth(a: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return a
    k = 2 * int(np.floor(3 * sigma)) + 1
    return cv2.GaussianBlur(a, (k, k), sigma)


# ------------------------------------------------------------------ brox / deepflow
def _brox(g0, g1, p, mask=None):
    """Brox et al. 2004 by coarse-to-fine warping around cv2.VariationalRefinement.

    At every pyramid level (each ``scale_factor`` of the previous, down to a
    side of ``min_size``) VariationalRefinement minimises
    delta*Psi(brightness) + gamma*Psi(gradient constancy) + alpha*Psi(smoothness)
    starting from the upsampled coarser flow. The defaults are OpenCV's
    DeepFlow (alpha=4, delta=1/6, gamma=5/3 for 0..255 images, scale 0.95,
    pre-smoothing 0.6, a cascade of linear resizes), with every weight
    exposed; ``level_sigma`` adds a blur before each downscale (about 1.5 with
    scale 0.8: 4x faster, as accurate on large smooth motion, but it loses
    small objects moving over a static background).
    """
    g0 = _presmooth(g0, p["presmooth_sigma"])
    g1 = _presmooth(g1, p["presmooth_sigma"])
    sizes = _pyramid_sizes(*g0.shape, p["scale_factor"], p["min_size"])
    vr = cv2.VariationalRefinement_create()
    vr.setAlpha(float(p["alpha"]))
    vr.setDelta(float(p["delta"]))
    vr.setGamma(float(p["gamma"]))
    vr.setFixedPointIterations(int(p["fixed_point_iterations"]))
    vr.setSorIterations(int(p["sor_iterations"]))
    vr.setOmega(float(p["omega"]))
    pyr0, pyr1 = _image_pyramid(g0, sizes, p["level_sigma"]), _image_pyramid(g1, sizes, p["level_sigma"])
    flow = np.zeros(sizes[-1] + (2,), np.float32)
    for k in range(len(sizes) - 1, -1, -1):
        flow = vr.calc(pyr0[k], pyr1[k], flow)
        if k > 0:
            flow = _resize_flow(flow, sizes[k - 1])
    return flow


def _deepflow(g0, g1, p, mask=None):
    """OpenCV's DeepFlow (no matching step; fixed parameters)."""
    return cv2.optflow.createOptFlow_DeepFlow().calc(g0, g1, None)


# ------------------------------------------------------------------ Black & Anandan
def _gnc_weight(x: np.ndarray, sigma: float, a: float) -> np.ndarray:
    """IRLS weight psi(x)/x of (1 - a) * quadratic + a * Lorentzian penalty.

    Lorentzian rho(x) = log(1 + x^2 / (2 sigma^2)): weight 2 / (2 sigma^2 + x^2);
    its quadratic at 0, x^2 / (2 sigma^2): weight 1 / sigma^2.
    """
    w = (2.0 * a) / (2.0 * sigma * sigma + x * x)
    if a < 1.0:
        w += (1.0 - a) / (sigma * sigma)
    return w


_DERIV = np.array([[1.0, -8.0, 0.0, 8.0, -1.0]], np.float32) / 12.0


def _neighbour_sum(wh, wv, u, out):
    """out = sum over the 4-neighbours n of pixel s of w(s, n) * u(n)."""
    out[:, -1] = 0.0
    np.multiply(wh, u[:, 1:], out=out[:, :-1])
    out[:, 1:] += wh * u[:, :-1]
    out[:-1, :] += wv * u[1:, :]
    out[1:, :] += wv * u[:-1, :]
    return out


def _incident_sum(wh, wv, shape):
    s = np.zeros(shape, np.float32)
    s[:, :-1] += wh
    s[:, 1:] += wh
    s[:-1, :] += wv
    s[1:, :] += wv
    return s


def _ba_level(i0, i1, u, v, a, p, grid):
    """Warping iterations of the BA energy at one pyramid level, GNC blend ``a``."""
    h, w = i0.shape
    lam, sd, ss = float(p["lambda"]), float(p["sigma_d"]), float(p["sigma_s"])
    omega, clip = float(p["omega"]), float(p["max_update"])
    xs, ys = grid
    red = (np.add.outer(np.arange(h), np.arange(w)) % 2) == 0
    black = ~red
    d0x = cv2.filter2D(i0, -1, _DERIV)
    d0y = cv2.filter2D(i0, -1, _DERIV.T)
    nu = np.empty_like(u)
    nv = np.empty_like(v)
    for _ in range(int(p["warps"])):
        mx, my = xs + u, ys + v
        i1w = cv2.remap(i1, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
        valid = (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)
        ix = 0.5 * (d0x + cv2.filter2D(i1w, -1, _DERIV))
        iy = 0.5 * (d0y + cv2.filter2D(i1w, -1, _DERIV.T))
        it = i1w - i0
        ix[~valid] = 0.0
        iy[~valid] = 0.0
        it[~valid] = 0.0
        u0, v0 = u.copy(), v.copy()
        c = it - ix * u0 - iy * v0  # data residual: ix*u + iy*v + c
        ixx, ixy, iyy = ix * ix, ix * iy, iy * iy
        for _ in range(int(p["irls_iterations"])):
            wd = _gnc_weight(ix * u + iy * v + c, sd, a)
            whu = lam * _gnc_weight(u[:, 1:] - u[:, :-1], ss, a)
            wvu = lam * _gnc_weight(u[1:, :] - u[:-1, :], ss, a)
            whv = lam * _gnc_weight(v[:, 1:] - v[:, :-1], ss, a)
            wvv = lam * _gnc_weight(v[1:, :] - v[:-1, :], ss, a)
            d11 = wd * ixx + _incident_sum(whu, wvu, (h, w))
            d22 = wd * iyy + _incident_sum(whv, wvv, (h, w))
            d12 = wd * ixy
            b1 = -wd * ix * c
            b2 = -wd * iy * c
            # relaxed block solve: x <- (1 - omega) x + omega D^-1 (b + N x)
            k = omega / np.maximum(d11 * d22 - d12 * d12, 1e-12)
            e11, e12, e22 = d11 * k, d12 * k, d22 * k
            for _ in range(int(p["sor_iterations"])):
                for colour in (red, black):
                    r1 = _neighbour_sum(whu, wvu, u, nu)
                    r1 += b1
                    r2 = _neighbour_sum(whv, wvv, v, nv)
                    r2 += b2
                    un = e22 * r1
                    un -= e12 * r2
                    vn = e11 * r2
                    vn -= e12 * r1
                    un += (1.0 - omega) * u
                    vn += (1.0 - omega) * v
                    np.copyto(u, un, where=colour)
                    np.copyto(v, vn, where=colour)
        np.clip(u, u0 - clip, u0 + clip, out=u)
        np.clip(v, v0 - clip, v0 + clip, out=v)
        if int(p["median_size"]) > 1:
            k = int(p["median_size"])
            u = cv2.medianBlur(u, k)
            v = cv2.medianBlur(v, k)
    return u, v


def _ba(g0, g1, p, mask=None):
    """Black & Anandan 1996 robust flow, our own vectorised implementation.

    Energy (BA 1996, the form of Sun, Roth & Black's port):
    sum_s rho_D(Ix du + Iy dv + It, sigma_d)
    + lambda sum_{n in N4(s)} [rho_S(u_s - u_n, sigma_s) + rho_S(v_s - v_n, sigma_s)],
    rho the Lorentzian. Graduated non-convexity: ``gnc_stages`` stages blend the
    penalties from quadratic (stage 0, a full pyramid of ``pyramid_factor``) to
    Lorentzian (last stage); later stages refine on ``gnc_pyramid_levels``
    levels of ``gnc_pyramid_factor``. At each level ``warps`` warps linearise
    the data term (update clipped to ``max_update`` px); each is solved by
    ``irls_iterations`` re-weightings of ``sor_iterations`` red-black SOR
    sweeps of the 2x2-coupled normal equations. Derivatives: the 5-tap filter
    [1, -8, 0, 8, -1] / 12 averaged over img0 and warped img1.

    Defaults: the structure of Sun et al.'s BA settings (3 GNC stages, pyramid
    factor 0.5 then 2 levels of 0.8, update clip 1 px, sigma_s 0.03), with
    sigma_d, lambda and the iteration counts tuned on synthetic_pair.
    Honest limits: not the authors' code; no structure-texture decomposition;
    the optional ``median_size`` filter is the "classic" trick of Sun et al.,
    not part of BA (off by default).
    """
    h, w = g0.shape
    g0 = _presmooth(g0, p["presmooth_sigma"])
    g1 = _presmooth(g1, p["presmooth_sigma"])
    n = int(p["gnc_stages"])
    u = v = None
    for stage in range(n):
        a = stage / (n - 1) if n > 1 else 1.0
        if stage == 0:
            sizes = _pyramid_sizes(h, w, p["pyramid_factor"], p["min_size"])
        else:
            sizes = _pyramid_sizes(h, w, p["gnc_pyramid_factor"], p["min_size"], int(p["gnc_pyramid_levels"]))
        if u is None:
            u = np.zeros(sizes[-1], np.float32)
            v = np.zeros(sizes[-1], np.float32)
        else:
            f = _resize_flow(np.dstack([u, v]), sizes[-1])
            u, v = np.ascontiguousarray(f[..., 0]), np.ascontiguousarray(f[..., 1])
        for k in range(len(sizes) - 1, -1, -1):
            lh, lw = sizes[k]
            if k == 0:
                i0, i1 = g0, g1
            else:
                i0 = cv2.resize(g0, (lw, lh), interpolation=cv2.INTER_AREA)
                i1 = cv2.resize(g1, (lw, lh), interpolation=cv2.INTER_AREA)
            grid = np.meshgrid(np.arange(lw, dtype=np.float32), np.arange(lh, dtype=np.float32))
            u, v = _ba_level(i0, i1, u, v, a, p, grid)
            if k > 0:
                f = _resize_flow(np.dstack([u, v]), sizes[k - 1])
                u, v = np.ascontiguousarray(f[..., 0]), np.ascontiguousarray(f[..., 1])
    return np.dstack([u, v]).astype(np.float32)


# ------------------------------------------------------------------ local and OpenCV methods
def _lk(g0, g1, p, mask=None):
    """Dense pyramidal Lucas-Kanade: cv2.calcOpticalFlowPyrLK at every pixel
    centre (or at the mask's pixels); NaN where LK reports failure."""
    h, w = g0.shape
    if mask is None:
        ys, xs = np.mgrid[0:h, 0:w]
        ys, xs = ys.ravel(), xs.ravel()
    else:
        ys, xs = np.nonzero(mask)
    out = np.full((h, w, 2), np.nan, np.float32)
    if len(xs) == 0:
        return out
    pts = np.stack([xs, ys], axis=1).astype(np.float32).reshape(-1, 1, 2)
    win = int(p["window"])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, int(p["iterations"]), float(p["epsilon"]))
    nxt, status, _ = cv2.calcOpticalFlowPyrLK(
        _u8(g0),
        _u8(g1),
        pts,
        None,
        winSize=(win, win),
        maxLevel=int(p["levels"]),
        criteria=crit,
        minEigThreshold=float(p["min_eigen"]),
    )
    d = (nxt - pts).reshape(-1, 2)
    d[status.ravel() == 0] = np.nan
    out[ys, xs] = d
    return out


_DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}
_DIS_SETTERS = {  # parameter: (setter, type)
    "finest_scale": ("setFinestScale", int),
    "patch_size": ("setPatchSize", int),
    "patch_stride": ("setPatchStride", int),
    "gradient_descent_iterations": ("setGradientDescentIterations", int),
    "variational_refinement_iterations": ("setVariationalRefinementIterations", int),
    "variational_refinement_alpha": ("setVariationalRefinementAlpha", float),
    "variational_refinement_delta": ("setVariationalRefinementDelta", float),
    "variational_refinement_gamma": ("setVariationalRefinementGamma", float),
    "use_mean_normalization": ("setUseMeanNormalization", bool),
    "use_spatial_propagation": ("setUseSpatialPropagation", bool),
}


def dis_auto_finest_scale(extent_px: int, preset_finest: int, min_px: float) -> int:
    """The finest pyramid level of DIS's ``finest_scale: auto``: the coarsest level, no
    coarser than the preset's own, at which the subject (``extent_px``, the longer side
    of the flow's mask box, or of the image without a mask) still measures ``min_px``.

    DIS's patches are 8 px wide at the finest level it computes and the field is
    interpolated below it: a part narrower than a patch there takes the motion of what
    surrounds it (a limb that of the background). The patch footprint is so bounded
    relative to the subject, whatever the image size (docs/METHOD.md 1c)."""
    s = 0
    while s < preset_finest and extent_px / 2 ** (s + 1) >= min_px:
        s += 1
    return s


def _dis(g0, g1, p, mask=None):
    """cv2 DIS: ``preset`` then every non-null override (``finest_scale: auto``: by the subject's size)."""
    d = cv2.DISOpticalFlow_create(_DIS_PRESETS[p["preset"]])
    for key, (setter, kind) in _DIS_SETTERS.items():
        if p.get(key) is not None and not (key == "finest_scale" and p[key] == "auto"):
            getattr(d, setter)(kind(p[key]))
    if p.get("finest_scale") == "auto":
        box = crop_box(mask, 0) if mask is not None else None
        extent = max(box[1] - box[0], box[3] - box[2]) if box is not None else max(g0.shape[:2])
        d.setFinestScale(dis_auto_finest_scale(int(extent), d.getFinestScale(), float(p["auto_min_px"])))
    return d.calc(_u8(g0), _u8(g1), None)


def _farneback(g0, g1, p, mask=None):
    flags = cv2.OPTFLOW_FARNEBACK_GAUSSIAN if p["gaussian_window"] else 0
    return cv2.calcOpticalFlowFarneback(
        g0,
        g1,
        None,
        float(p["pyr_scale"]),
        int(p["levels"]),
        int(p["window"]),
        int(p["iterations"]),
        int(p["poly_n"]),
        float(p["poly_sigma"]),
        flags,
    )


def _tvl1(g0, g1, p, mask=None):
    """cv2.optflow Dual TV-L1 (intensities passed as float 0..1, its convention)."""
    t = cv2.optflow.DualTVL1OpticalFlow_create(
        tau=float(p["tau"]),
        lambda_=float(p["lambda"]),
        theta=float(p["theta"]),
        nscales=int(p["scales"]),
        warps=int(p["warps"]),
        epsilon=float(p["epsilon"]),
        innnerIterations=int(p["inner_iterations"]),
        outerIterations=int(p["outer_iterations"]),
        scaleStep=float(p["scale_step"]),
        gamma=float(p["gamma"]),
        medianFiltering=int(p["median_filtering"]),
    )
    return t.calc(g0 / 255.0, g1 / 255.0, None)


_RLOF_INTERP = {"epic": cv2.optflow.INTERP_EPIC, "geo": cv2.optflow.INTERP_GEO, "ric": cv2.optflow.INTERP_RIC}


def _rlof(c0, c1, p, mask=None):
    """cv2.optflow dense RLOF (cross-based support regions: RGB input)."""
    prm = cv2.optflow.RLOFOpticalFlowParameter_create()
    prm.setSmallWinSize(int(p["small_window"]))
    prm.setLargeWinSize(int(p["large_window"]))
    prm.setMaxLevel(int(p["levels"]))
    prm.setMaxIteration(int(p["iterations"]))
    step = int(p["grid_step"])
    return cv2.optflow.calcOpticalFlowDenseRLOF(
        _u8(c0),
        _u8(c1),
        None,
        rlofParam=prm,
        forwardBackwardThreshold=float(p["forward_backward_threshold"]),
        gridStep=(step, step),
        interp_type=_RLOF_INTERP[p["interpolation"]],
        use_post_proc=bool(p["post_processing"]),
        use_variational_refinement=bool(p["variational_refinement"]),
    )


# ------------------------------------------------------------------ the registry
METHODS: dict[str, FlowMethod] = {
    m.name: m
    for m in [
        FlowMethod(
            "brox",
            _brox,
            colour=False,
            summary=_brox.__doc__.splitlines()[0],
            defaults={
                "alpha": 4.0,
                "delta": 0.5 / 3,
                "gamma": 5.0 / 3,
                "scale_factor": 0.95,
                "min_size": 25,
                "fixed_point_iterations": 5,
                "sor_iterations": 25,
                "omega": 1.6,
                "presmooth_sigma": 0.6,
                "level_sigma": 0.0,
            },
        ),
        FlowMethod("deepflow", _deepflow, colour=False, summary=_deepflow.__doc__.splitlines()[0], defaults={}),
        FlowMethod(
            "ba",
            _ba,
            colour=False,
            summary=_ba.__doc__.splitlines()[0],
            defaults={
                "lambda": 0.06,
                "sigma_d": 3.0,
                "sigma_s": 0.03,
                "gnc_stages": 3,
                "pyramid_factor": 0.5,
                "gnc_pyramid_factor": 0.8,
                "gnc_pyramid_levels": 2,
                "min_size": 16,
                "warps": 3,
                "irls_iterations": 1,
                "sor_iterations": 10,
                "omega": 1.9,
                "max_update": 1.0,
                "median_size": 0,
                "presmooth_sigma": 0.0,
            },
        ),
        FlowMethod(
            "lk",
            _lk,
            colour=False,
            uses_mask=True,
            summary=_lk.__doc__.splitlines()[0],
            defaults={"window": 15, "levels": 3, "iterations": 30, "epsilon": 0.01, "min_eigen": 1e-4},
        ),
        FlowMethod(
            "dis",
            _dis,
            colour=False,
            uses_mask=True,
            summary=_dis.__doc__.splitlines()[0],
            choices={"preset": list(_DIS_PRESETS)},
            defaults={"preset": "medium", **dict.fromkeys(_DIS_SETTERS), "finest_scale": 0, "auto_min_px": 200.0},
        ),
        FlowMethod(
            "farneback",
            _farneback,
            colour=False,
            summary="cv2.calcOpticalFlowFarneback.",
            defaults={
                "pyr_scale": 0.5,
                "levels": 5,
                "window": 15,
                "iterations": 3,
                "poly_n": 5,
                "poly_sigma": 1.1,
                "gaussian_window": False,
            },
        ),
        FlowMethod(
            "tvl1",
            _tvl1,
            colour=False,
            summary=_tvl1.__doc__.splitlines()[0],
            defaults={
                "tau": 0.25,
                "lambda": 0.15,
                "theta": 0.3,
                "scales": 5,
                "warps": 5,
                "epsilon": 0.01,
                "inner_iterations": 30,
                "outer_iterations": 10,
                "scale_step": 0.8,
                "gamma": 0.0,
                "median_filtering": 5,
            },
        ),
        FlowMethod(
            "rlof",
            _rlof,
            colour=True,
            summary=_rlof.__doc__.splitlines()[0],
            choices={"interpolation": list(_RLOF_INTERP)},
            defaults={
                "grid_step": 6,
                "forward_backward_threshold": 1.0,
                "interpolation": "geo",
                "small_window": 9,
                "large_window": 21,
                "levels": 4,
                "iterations": 30,
                "post_processing": True,
                "variational_refinement": False,
            },
        ),
    ]
}


def method_params(method: str, params: dict | None = None) -> dict:
    """The method's defaults with ``params`` over them; unknown keys are an error."""
    m = _method(method)
    params = dict(params or {})
    unknown = sorted(set(params) - set(m.defaults))
    if unknown:
        raise MeshtrackError(f"optical flow {method!r}: unknown parameter(s) {unknown}; known: {sorted(m.defaults)}")
    out = copy.deepcopy(m.defaults)
    out.update(params)
    for key, allowed in m.choices.items():
        if out[key] not in allowed:
            raise MeshtrackError(f"optical flow {method!r}: {key} must be one of {allowed}, got {out[key]!r}")
    return out


def _method(method: str) -> FlowMethod:
    try:
        return METHODS[method]
    except KeyError:
        raise MeshtrackError(f"unknown optical flow method {method!r}; known: {sorted(METHODS)}") from None


def compute_flow(
    method: str, img0, img1, params: dict | None = None, mask=None, *, margin: int = MASK_MARGIN
) -> np.ndarray:
    """Forward flow img0 -> img1 as (H, W, 2) float32 (see the module docstring).

    img0, img1 (H, W, 3) uint8 or float 0..255 (or (H, W) grey); params override
    the method's defaults (``METHODS[method].defaults``); mask (H, W) bool or
    None: with a mask, flow is computed around it and is NaN outside it.
    """
    m = _method(method)
    p = method_params(method, params)
    a0, a1 = np.asarray(img0), np.asarray(img1)
    if a0.shape != a1.shape:
        raise MeshtrackError(f"optical flow: images differ in shape, {a0.shape} vs {a1.shape}")
    H, W = a0.shape[:2]
    prep = _rgb if m.colour else _grey
    if mask is None:
        a0, a1 = _as_image(a0, "img0"), _as_image(a1, "img1")
        return np.ascontiguousarray(m.func(prep(a0), prep(a1), p, None), dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (H, W):
        raise MeshtrackError(f"optical flow: mask is {mask.shape}, images are {(H, W)}")
    out = np.full((H, W, 2), np.nan, np.float32)
    box = crop_box(mask, margin)
    if box is None:
        return out
    y0, y1, x0, x1 = box
    # only the window is converted and checked: the method sees nothing else
    c0, c1 = _as_image(a0[y0:y1, x0:x1], "img0"), _as_image(a1[y0:y1, x0:x1], "img1")
    sub_mask = mask[y0:y1, x0:x1]
    sub = m.func(prep(c0), prep(c1), p, sub_mask if m.uses_mask else None)
    np.copyto(out[y0:y1, x0:x1], sub, where=sub_mask[..., None])
    return out


# ------------------------------------------------------------------ what a flow can measure
def aperture_tau(noise: float, prior_px: float, window_px: float) -> float:
    """The structure-tensor energy ((grey levels / px)^2) at which :func:`aperture_filter` keeps
    half of a flow component: image noise of ``noise`` grey levels over a Gaussian window of
    sigma ``window_px`` (4 pi window_px^2 pixels) measures a displacement as well as a zero-mean
    prior on it of ``prior_px`` pixels standard deviation does."""
    return float(noise) ** 2 / (4.0 * np.pi * float(window_px) ** 2 * float(prior_px) ** 2)


def aperture_filter(
    flow: np.ndarray,
    image: np.ndarray,
    tau: float,
    presmooth_px: float = 1.0,
    window_px: float = 3.0,
    spread_px: float = 0.0,
) -> np.ndarray:
    """``flow`` (H, W, 2) with each pixel's vector o replaced by M o + (I - M) o_n, M =
    S (S + tau I)^-1: what the image measures of the flow there, and the rest from o_n, the
    flow its measured surroundings have (a meshtrack addition, docs/METHOD.md 2).

    S is the Gaussian-weighted (sigma ``window_px``) mean of grad I grad I^T of the grey image
    blurred by ``presmooth_px`` (grey levels per pixel). Where the image is textured in every
    direction (S >> tau) the flow is kept; along an edge only its component across the edge;
    on a uniform surface, where any flow is a guess (the aperture problem), nearly nothing of
    it: a flow method fills such regions in from its smoothness term and the noise, and that
    fill-in moves a still surface. o_n = (G * M)^-1 (G * M o), G a Gaussian of sigma
    ``spread_px``: the flow that best explains what the neighbourhood measures, each pixel in
    the directions it measures, so that a uniform patch takes the motion its textured
    surroundings and its outline measure (an outline only across itself), and a moving surface
    of low contrast keeps moving. ``spread_px`` 0: o_n = 0 (a zero-motion prior). NaN flow stays NaN and counts as
    unmeasured. ``image`` (H, W, 3) or (H, W), any range (0..255)."""
    f = np.asarray(flow, dtype=np.float32)
    if tau <= 0:
        return f
    g = np.asarray(image, dtype=np.float32)
    if g.ndim == 3:  # the mean of the channels (cv2.transform: a tenth of the time of numpy's mean)
        g = cv2.transform(g, np.full((1, g.shape[2]), 1.0 / g.shape[2], np.float32))
    if g.shape[:2] != f.shape[:2]:
        raise ValueError(f"aperture_filter: image {g.shape} and flow {f.shape} differ")
    if presmooth_px > 0:
        g = cv2.GaussianBlur(g, (0, 0), float(presmooth_px))
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0  # grey levels per pixel
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    # the three products blurred in one call (one pass over a 3-channel image)
    a, b, c = cv2.split(cv2.GaussianBlur(cv2.merge([gx * gx, gx * gy, gy * gy]), (0, 0), float(window_px)))
    t = np.float32(tau)
    det = (a + t) * (c + t) - b * b  # > 0: S is positive semi-definite
    m00, m01, m11 = (a * (c + t) - b * b) / det, b * t / det, (c * (a + t) - b * b) / det  # M = M^T
    finite = np.isfinite(f[..., 0]) & np.isfinite(f[..., 1])
    u, v = np.where(finite, f[..., 0], 0.0), np.where(finite, f[..., 1], 0.0)
    mu, mv = m00 * u + m01 * v, m01 * u + m11 * v  # M o
    out = np.empty_like(f)
    if spread_px > 0:
        # o_n = (G * M)^-1 (G * M o), the flow that best explains the measured parts of the
        # neighbourhood's flows: an outline measures only the motion across it, and says
        # nothing of the motion along it
        # weights of zero where there is no flow (M o is zero there already: o is)
        m00, m01, m11 = (np.where(finite, x, np.float32(0.0)) for x in (m00, m01, m11))
        nu, nv = _neighbourhood_flow(m00, m01, m11, mu, mv, float(spread_px))
        mu = mu + (1 - m00) * nu - m01 * nv  # + (I - M) o_n
        mv = mv - m01 * nu + (1 - m11) * nv
    out[..., 0] = np.where(finite, mu, np.nan)
    out[..., 1] = np.where(finite, mv, np.nan)
    return out


def _neighbourhood_flow(m00, m01, m11, mu, mv, spread_px: float) -> tuple[np.ndarray, np.ndarray]:
    """o_n = (G * M)^-1 (G * M o) of :func:`aperture_filter`, (u, v) at full resolution.

    o_n is smooth on the scale of ``spread_px``, so it is computed on a grid ``s`` times
    coarser, s = floor(spread_px / 3) (area-averaged fields, a Gaussian of sigma
    spread_px / s >= 3 grid cells, the box adding s^2 / 12 < 1 % to its variance), and
    interpolated back: at the paper's scale (spread about 17 px) that is 25 times fewer
    pixels and a 5 times shorter kernel than the same Gaussians at full resolution."""
    h, w = mu.shape
    s = max(1, int(spread_px // 3))
    fields = (m00, m01, m11, mu, mv)
    if s > 1:
        small = (max(1, -(-w // s)), max(1, -(-h // s)))
        fields = tuple(cv2.resize(x, small, interpolation=cv2.INTER_AREA) for x in fields)
    # nothing is measured outside the image: zeros there (a reflected border would differ
    # between the two grids, whose border cells are not centred alike)
    s00, s01, s11, su, sv = (cv2.GaussianBlur(x, (0, 0), spread_px / s, borderType=cv2.BORDER_CONSTANT) for x in fields)
    eps = np.float32(1e-3)  # a direction nothing around measures: o_n = 0 there
    det_n = (s00 + eps) * (s11 + eps) - s01 * s01
    nu = ((s11 + eps) * su - s01 * sv) / det_n
    nv = ((s00 + eps) * sv - s01 * su) / det_n
    if s > 1:
        nu, nv = (cv2.resize(x, (w, h), interpolation=cv2.INTER_LINEAR) for x in (nu, nv))
    return nu, nv


# ------------------------------------------------------------------ scoring
def flow_error_stats(
    flow: np.ndarray, gt: np.ndarray, region: np.ndarray | None = None, outlier_px: float = OUTLIER_PX
) -> dict:
    """Sums for the end-point error of ``flow`` against ``gt`` (both (H, W, 2)).

    Scored pixels: inside ``region`` (H, W) bool (all if None) where ``gt`` is
    finite. An estimate that is not finite there counts as missing and as an
    outlier. Returns pixels, missing, epe_sum (over finite estimates) and
    outliers (error > outlier_px, or missing); combine with summarize_errors.
    """
    flow, gt = np.asarray(flow, np.float64), np.asarray(gt, np.float64)
    if flow.shape != gt.shape or flow.ndim != 3 or flow.shape[2] != 2:
        raise ValueError(f"flow {flow.shape} and ground truth {gt.shape} must both be (H, W, 2)")
    sel = np.isfinite(gt).all(axis=2)
    if region is not None:
        sel &= np.asarray(region, bool)
    err = np.linalg.norm(flow[sel] - gt[sel], axis=1)
    ok = np.isfinite(err)
    return {
        "pixels": int(sel.sum()),
        "missing": int((~ok).sum()),
        "epe_sum": float(err[ok].sum()),
        "outliers": int((err[ok] > outlier_px).sum() + (~ok).sum()),
    }


def summarize_errors(stats: list[dict]) -> dict:
    """Combine flow_error_stats sums: epe (mean over finite estimates, px),
    outliers (share of scored pixels with error > 3 px or no estimate),
    pixels, missing. NaN when nothing was scored."""
    pixels = sum(s["pixels"] for s in stats)
    missing = sum(s["missing"] for s in stats)
    valid = pixels - missing
    return {
        "epe": sum(s["epe_sum"] for s in stats) / valid if valid else float("nan"),
        "outliers": sum(s["outliers"] for s in stats) / pixels if pixels else float("nan"),
        "pixels": pixels,
        "missing": missing,
    }


def epe_report(scored) -> dict:
    """The end-point error of many frame pairs: ``scored`` yields (camera, frame, stats) with the
    flow_error_stats of each. Returns {"overall": summarize_errors of all, "per_camera": camera ->
    summarize_errors of its frame pairs, "per_frame_epe": camera -> {"<frame, 6 digits>": epe}},
    cameras in the order they first come."""
    per_cam: dict[str, list[dict]] = {}
    per_frame: dict[str, dict[str, float]] = {}
    for cam, t, s in scored:
        per_cam.setdefault(cam, []).append(s)
        per_frame.setdefault(cam, {})[f"{int(t):06d}"] = summarize_errors([s])["epe"]
    return {
        "overall": summarize_errors([s for stats in per_cam.values() for s in stats]),
        "per_camera": {cam: summarize_errors(stats) for cam, stats in per_cam.items()},
        "per_frame_epe": per_frame,
    }


# ------------------------------------------------------------------ a synthetic test pair
def smooth_flow_field(height: int, width: int, max_disp: float, seed: int = 0, components: int = 4):
    """A smooth non-rigid displacement field as a function of continuous pixel
    coordinates: returns f(x, y) -> (u, v), arrays of x's shape, with |f| <= max_disp
    over the image (sums of low-frequency plane waves, at most 1.5 cycles across)."""
    rng = np.random.default_rng(seed)
    waves = []
    for _ in range(components):
        kx, ky = rng.uniform(-1.5, 1.5, 2)
        waves.append((kx / width, ky / height, rng.uniform(0, 2 * np.pi), rng.normal(size=2)))
    scale = max_disp / sum(np.linalg.norm(w[3]) for w in waves) if waves else 0.0

    def f(x, y):
        u = np.zeros_like(x, dtype=np.float64)
        v = np.zeros_like(x, dtype=np.float64)
        for kx, ky, ph, amp in waves:
            c = np.cos(2 * np.pi * (kx * x + ky * y) + ph)
            u += amp[0] * c
            v += amp[1] * c
        return u * scale, v * scale

    return f


def synthetic_texture(height: int, width: int, seed: int = 0, flat_patches: int = 0) -> np.ndarray:
    """An RGB float32 0..255 texture (height, width, 3): band-limited noise over
    several octaves (finest period about 4 px), optionally with ``flat_patches``
    uniformly coloured ellipses (the hard case of untextured clothing)."""
    rng = np.random.default_rng(seed)
    tex = np.zeros((height, width, 3), np.float32)
    for octave, weight in ((4, 0.35), (8, 0.3), (16, 0.2), (48, 0.15)):
        g = rng.uniform(-1, 1, (height // octave + 3, width // octave + 3, 3)).astype(np.float32)
        up = cv2.resize(g, ((g.shape[1]) * octave, (g.shape[0]) * octave), interpolation=cv2.INTER_CUBIC)
        tex += weight * up[octave : octave + height, octave : octave + width]
    tex = 128 + 110 * np.tanh(1.6 * tex)
    for _ in range(flat_patches):
        centre = (int(rng.uniform(0, width)), int(rng.uniform(0, height)))
        axes = (int(rng.uniform(0.06, 0.16) * width), int(rng.uniform(0.06, 0.16) * height))
        colour = tuple(float(c) for c in rng.uniform(30, 225, 3))
        cv2.ellipse(tex, centre, axes, float(rng.uniform(0, 180)), 0, 360, colour, -1, cv2.LINE_AA)
    return np.clip(tex, 0, 255).astype(np.float32)


def synthetic_pair(
    height: int = 256, width: int = 256, max_disp: float = 6.0, seed: int = 0, flat_patches: int = 0, noise: float = 0.0
):
    """A textured image pair with a known smooth non-rigid forward flow.

    Returns img0, img1 (H, W, 3) float32 0..255 and the flow (H, W, 2) float32
    that carries img0's pixel centres into img1 (DATASET.md convention): img1 at
    p + f(p) shows what img0 shows at p. img1 is sampled (bicubic) from the
    same texture at the inverse map, found by fixed-point iteration.
    """
    pad = int(np.ceil(max_disp)) + 8
    tex = synthetic_texture(height + 2 * pad, width + 2 * pad, seed, flat_patches)
    f = smooth_flow_field(height, width, max_disp, seed + 1)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    # pixel-centre coordinates (x + 0.5, y + 0.5); the displacement is the same in index units
    gu, gv = f(xs + 0.5, ys + 0.5)
    qx, qy = xs.copy(), ys.copy()
    for _ in range(50):  # solve q + f(q) = p for every pixel p of img1
        fu, fv = f(qx + 0.5, qy + 0.5)
        nx, ny = xs - fu, ys - fv
        done = max(np.abs(nx - qx).max(), np.abs(ny - qy).max()) < 1e-6
        qx, qy = nx, ny
        if done:
            break
    img0 = tex[pad : pad + height, pad : pad + width].copy()
    img1 = cv2.remap(
        tex,
        (qx + pad).astype(np.float32),
        (qy + pad).astype(np.float32),
        cv2.INTER_CUBIC,
        borderMode=cv2.BORDER_REFLECT,
    )
    rng = np.random.default_rng(seed + 2)
    if noise > 0:
        img0 = img0 + rng.normal(0, noise, img0.shape).astype(np.float32)
        img1 = img1 + rng.normal(0, noise, img1.shape).astype(np.float32)
    img0 = np.clip(img0, 0, 255).astype(np.float32)
    img1 = np.clip(img1, 0, 255).astype(np.float32)
    return img0, img1, np.dstack([gu, gv]).astype(np.float32)
