"""Panorama data, value mapping and hole masks for the inpainting network (docs/design.md section 9.4).

Everything here works on equirectangular panoramas in the convention of docs/design.md section 1
(W = 2H; column u has longitude phi = 2*pi*(u+0.5)/W - pi, row v elevation
theta = pi/2 - pi*(v+0.5)/H; direction d = (cos(theta) sin(phi), -sin(theta), cos(theta) cos(phi))).

Value mapping (mirrored exactly by geomr::ToneMapping and geomr::packNetworkInput, see
inpainting.hpp):
  luminance  L = 0.2126 R + 0.7152 G + 0.0722 B            (linear Rec.709 radiance)
  exposure   s = 18 / exp(mean over known pixels of ln(max(L, 1e-4)))
  tone map   t = clamp(ln(1 + s x) / ln(1 + 6400), 0, 1)   (per channel; x linear radiance)
  network    n = 2 t - 1 in [-1, 1], holes pre-filled by pull_push in t; the fourth input
             channel is the mask (1 known, 0 hole). Output (input + correction) n', clamped to
             [-1, 1] -> t' = (n' + 1) / 2 -> x = (exp(t' ln 6401) - 1) / s.
This is a logarithm with a toe: the geometric-mean luminance maps to t = 0.34, 1/10 of it to 0.12,
and radiance above 355x the geometric mean clips (the sun); the network is a fill-in, not a
light-source estimator.
"""

import glob
import math
import os

import cv2
import numpy as np

NET_W, NET_H = 256, 128
MID_GREY = 18.0
LOG_RANGE = 6400.0
LUM_FLOOR = 1e-4
LUM_WEIGHTS = np.array([0.2126, 0.7152, 0.0722], np.float32)


def load_hdr_rgb(path):
    """Reads a Radiance .hdr (or EXR) panorama as float32 RGB, linear."""
    os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
    img = cv2.imread(path, cv2.IMREAD_ANYDEPTH | cv2.IMREAD_COLOR)
    if img is None:
        raise IOError(f"cannot read panorama {path}")
    return np.ascontiguousarray(img[:, :, ::-1].astype(np.float32))


def list_panoramas(folder):
    files = sorted(glob.glob(os.path.join(folder, "*.hdr")) + glob.glob(os.path.join(folder, "*.exr")))
    if not files:
        raise IOError(f"no .hdr/.exr panoramas in {folder}")
    return files


def exposure_scale(rgb, known):
    """s = 18 / geometric-mean luminance of the known pixels (rgb HxWx3 linear, known HxW bool)."""
    lum = np.maximum(rgb @ LUM_WEIGHTS, LUM_FLOOR)
    sel = lum[known] if known.any() else lum.reshape(-1)
    return MID_GREY / float(np.exp(np.mean(np.log(sel))))


def to_tone(rgb, scale):
    return np.clip(np.log1p(rgb * scale) / math.log1p(LOG_RANGE), 0.0, 1.0)


def from_tone(t, scale):
    return np.expm1(np.clip(t, 0.0, 1.0) * math.log1p(LOG_RANGE)) / scale


# ---------------------------------------------------------------------------------------------
# Sphere geometry
# ---------------------------------------------------------------------------------------------

def pixel_directions(w, h):
    """Unit world directions (h, w, 3) of pixel centres, docs/design.md section 1."""
    u = (np.arange(w, dtype=np.float64) + 0.5) / w
    v = (np.arange(h, dtype=np.float64) + 0.5) / h
    phi = 2 * math.pi * u - math.pi
    theta = math.pi / 2 - math.pi * v
    phi, theta = np.meshgrid(phi, theta)
    return np.stack([np.cos(theta) * np.sin(phi), -np.sin(theta), np.cos(theta) * np.cos(phi)], -1)


def rotation(yaw, pitch, roll):
    """World rotation: yaw about -Y (up), pitch about X, roll about Z; radians."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return ry @ rx @ rz


def direction_to_uv(d, w, h):
    """Continuous pixel coordinates (x, y) of directions d (..., 3), as cv2.remap wants them."""
    phi = np.arctan2(d[..., 0], d[..., 2])
    theta = np.arcsin(np.clip(-d[..., 1], -1, 1))
    x = (phi + math.pi) / (2 * math.pi) * w - 0.5
    y = (math.pi / 2 - theta) / math.pi * h - 0.5
    return x.astype(np.float32), y.astype(np.float32)


def rotate_panorama(rgb, rot, out_w, out_h):
    """Resamples panorama rgb (any size, W = 2H) into out_w x out_h seen through rotation rot.
    Horizontal wrap-around is handled by padding the source with its own columns."""
    h, w = rgb.shape[:2]
    d = pixel_directions(out_w, out_h) @ rot.T
    x, y = direction_to_uv(d, w, h)
    pad = 4
    src = np.concatenate([rgb[:, -pad:], rgb, rgb[:, :pad]], axis=1)
    return cv2.remap(src, x + pad, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


# ---------------------------------------------------------------------------------------------
# Hole masks (1 = known, 0 = hole), NET_H x NET_W float32
# ---------------------------------------------------------------------------------------------

def _perlin_periodic(h, w, cells_x, cells_y, rng):
    """2D gradient (Perlin) noise, periodic in x with cells_x cells across the width."""
    angles = rng.uniform(0, 2 * math.pi, (cells_y + 1, cells_x))
    grads = np.stack([np.cos(angles), np.sin(angles)], -1)
    grads = np.concatenate([grads, grads[:, :1]], axis=1)  # wrap in x
    xs = (np.arange(w) + 0.5) / w * cells_x
    ys = (np.arange(h) + 0.5) / h * cells_y
    x, y = np.meshgrid(xs, ys)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0

    def dot(ix, iy, dx, dy):
        g = grads[iy, ix]
        return g[..., 0] * dx + g[..., 1] * dy

    n00 = dot(x0, y0, fx, fy)
    n10 = dot(x0 + 1, y0, fx - 1, fy)
    n01 = dot(x0, y0 + 1, fx, fy - 1)
    n11 = dot(x0 + 1, y0 + 1, fx - 1, fy - 1)
    sx = fx * fx * fx * (fx * (fx * 6 - 15) + 10)
    sy = fy * fy * fy * (fy * (fy * 6 - 15) + 10)
    return (n00 * (1 - sx) + n10 * sx) * (1 - sy) + (n01 * (1 - sx) + n11 * sx) * sy


def perlin_mask(rng, hole_min=0.3, hole_max=0.6, h=NET_H, w=NET_W):
    """Fractal Perlin noise thresholded so that a share in [hole_min, hole_max] is hole."""
    base = int(rng.integers(2, 6))
    noise = np.zeros((h, w))
    amp = 1.0
    for octave in range(4):
        c = base * 2 ** octave
        noise += amp * _perlin_periodic(h, w, 2 * c, c, rng)
        amp *= 0.5
    share = rng.uniform(hole_min, hole_max)
    thr = np.quantile(noise, share)
    return (noise >= thr).astype(np.float32)


def stitching_mask(rng, h=NET_H, w=NET_W):
    """Coverage a stitched cubemap has after a hand-held camera path (docs/design.md section 9.3): the union of
    camera frusta (horizontal FOV 55-75 degrees, 4:3) along a yaw sweep near the horizon with a
    little pitch and jitter. Ceiling, floor and the unvisited yaw range stay holes."""
    d = pixel_directions(w, h).reshape(-1, 3)
    covered = np.zeros(d.shape[0], bool)
    hfov = math.radians(rng.uniform(55, 75))
    tx = math.tan(hfov / 2)
    ty = tx * 0.75
    sweeps = 1 if rng.uniform() < 0.5 else 2
    for _ in range(sweeps):
        sweep = math.radians(rng.uniform(60, 360))
        yaw0 = rng.uniform(-math.pi, math.pi)
        pitch0 = math.radians(rng.uniform(-25, 25))
        n = int(rng.integers(8, 40))
        for k in range(n):
            yaw = yaw0 + sweep * k / max(n - 1, 1) + rng.normal(0, 0.05)
            pitch = pitch0 + math.radians(rng.normal(0, 8))
            roll = math.radians(rng.normal(0, 3))
            r = rotation(yaw, pitch, roll)  # camera-to-world; camera looks along its +Z
            c = d @ r  # world -> camera: r^T d
            z = c[:, 2]
            ok = (z > 1e-3)
            with np.errstate(divide="ignore", invalid="ignore"):
                ok &= np.abs(c[:, 0] / z) < tx
                ok &= np.abs(c[:, 1] / z) < ty
            covered |= ok
    return covered.reshape(h, w).astype(np.float32)


def random_mask(rng):
    """Training mix: 60 % Perlin holes (30-60 %), 40 % simulated stitching coverage."""
    if rng.uniform() < 0.6:
        return perlin_mask(rng, 0.2, 0.7)
    m = stitching_mask(rng)
    if m.mean() > 0.95 or m.mean() < 0.05:
        return perlin_mask(rng, 0.2, 0.7)
    return m


# ---------------------------------------------------------------------------------------------
# Pull-push (the network's starting point; mirrors geomr::pullPushFill exactly)
# ---------------------------------------------------------------------------------------------

def _pull(color, weight):
    """One level down: the weighted mean of each 2 x 2 block (odd sizes padded with weight 0),
    weight min(1, sum of the four weights)."""
    h, w = weight.shape
    ph, pw = h + h % 2, w + w % 2
    wp = np.zeros((ph, pw), np.float32)
    wp[:h, :w] = weight
    cp = np.zeros((ph, pw, color.shape[2]), np.float32)
    cp[:h, :w] = color * weight[..., None]
    wsum = wp.reshape(ph // 2, 2, pw // 2, 2).sum((1, 3))
    acc = cp.reshape(ph // 2, 2, pw // 2, 2, -1).sum((1, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        coarse = np.where(wsum[..., None] > 0, acc / wsum[..., None], 0).astype(np.float32)
    return coarse, np.minimum(1.0, wsum).astype(np.float32)


def _push(color, weight, coarse):
    """fine = w fine + (1 - w) bilinear(coarse); coarse pixel i sits on fine coordinate 2i + 0.5;
    wraps horizontally, clamps vertically."""
    h, w = weight.shape
    ch, cw = coarse.shape[:2]
    cy = np.clip((np.arange(h, dtype=np.float32) - 0.5) * 0.5, 0, ch - 1)
    y0 = cy.astype(int)
    y1 = np.minimum(y0 + 1, ch - 1)
    ty = (cy - y0)[:, None, None]
    cx = (np.arange(w, dtype=np.float32) - 0.5) * 0.5
    fx = np.floor(cx)
    tx = (cx - fx)[None, :, None]
    x0 = fx.astype(int) % cw
    x1 = (x0 + 1) % cw
    top = (1 - tx) * coarse[y0][:, x0] + tx * coarse[y0][:, x1]
    bottom = (1 - tx) * coarse[y1][:, x0] + tx * coarse[y1][:, x1]
    up = (1 - ty) * top + ty * bottom
    wk = weight[..., None]
    return (wk * color + (1 - wk) * up).astype(np.float32)


def pull_push(color, known):
    """Fills color (H x W x C float) where known (H x W, 1 known / 0 hole) is 0, horizontally
    periodic. Known pixels are returned unchanged. Needs at least one known pixel."""
    weight = np.clip(known.astype(np.float32), 0, 1)
    if not (weight > 0).any():
        raise ValueError("pull_push: no known pixel")
    levels = [(np.where(weight[..., None] > 0, color, 0).astype(np.float32), weight)]
    while levels[-1][1].shape[0] > 1 or levels[-1][1].shape[1] > 1:
        levels.append(_pull(*levels[-1]))
    filled = levels[-1][0]
    for c, w in reversed(levels[:-1]):
        filled = _push(c, w, filled)
    return np.where(weight[..., None] >= 1, color, filled).astype(np.float32)
