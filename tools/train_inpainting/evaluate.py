#!/usr/bin/python3
"""Evaluates `geomr inpaint` (network and pull-push) on the dev panoramas (never trained on).

  /usr/bin/python3 tools/train_inpainting/evaluate.py --geomr build/apps/geomr --out /tmp/inpaint-eval

For every dev panorama (1024 x 512, linear HDR) it makes, with a fixed seed, Perlin-noise masks
with 30-60 % holes and simulated stitching-coverage masks (hand-held camera sweeps that miss
ceiling, floor and part of the yaw range), runs the geomr binary once per method, and scores the
holes only. Scores are in the tone domain the network works in (panorama_data.py: exposure from the
known pixels, t = ln(1 + s x) / ln(1 + 6400) in [0, 1]), so that dark and bright scenes weigh alike:
  PSNR = 10 log10(1 / MSE) over hole pixels and channels;
  SSIM (Wang et al. 2004, Gaussian window sigma 1.5, per channel) averaged over hole pixels.
With --env-eval DIR it also uses the stitching coverage that `geomr env-eval` left on each
panorama's camera paths (the hand-held path misses ceiling and floor) as hole masks.
Writes OUT/report.json and OUT/grid.png (input, mask, network, pull-push, truth per row).
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import time

os.environ["OPENCV_IO_ENABLE_OPENEXR"] = "1"  # before OpenCV's first EXR read

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import panorama_data as pd  # noqa: E402

METHODS = {
    "network": ["--method", "nn"],
    "pullpush": ["--method", "pullpush"],
}


def ssim_map(a, b):
    c1, c2 = 0.01 ** 2, 0.03 ** 2

    def blur(x):
        return cv2.GaussianBlur(x, (11, 11), 1.5, borderType=cv2.BORDER_REFLECT)

    maps = []
    for c in range(3):
        x, y = a[..., c].astype(np.float64), b[..., c].astype(np.float64)
        mx, my = blur(x), blur(y)
        sxx = blur(x * x) - mx * mx
        syy = blur(y * y) - my * my
        sxy = blur(x * y) - mx * my
        maps.append(((2 * mx * my + c1) * (2 * sxy + c2)) /
                    ((mx * mx + my * my + c1) * (sxx + syy + c2)))
    return np.mean(maps, axis=0)


def scores(truth, result, known):
    scale = pd.exposure_scale(truth, known)
    t, r = pd.to_tone(truth, scale), pd.to_tone(result, scale)
    hole = ~known
    mse = float(np.mean((t[hole] - r[hole]) ** 2))
    return {"psnr_db": 10 * np.log10(1.0 / max(mse, 1e-12)),
            "ssim": float(np.mean(ssim_map(t, r)[hole])),
            "known_max_abs_change": float(np.abs(truth[known] - result[known]).max())}


def display(rgb, ref_scale):
    """The display mapping of geomr's PNG output: exposure, Reinhard, sRGB (8-bit BGR)."""
    v = np.maximum(rgb * ref_scale, 0)
    v = v / (1 + v)
    v = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)
    return np.clip(v[..., ::-1] * 255 + 0.5, 0, 255).astype(np.uint8)


def main():
    root = os.path.abspath(os.path.join(os.path.dirname(__file__), "../.."))
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--geomr", default=os.path.join(root, "build/apps/geomr"))
    p.add_argument("--model", default=os.path.join(root, "data/models/inpainting.onnx"))
    p.add_argument("--dev", default=os.path.join(root, "../shared/data/panoramas/dev"))
    p.add_argument("--out", default="/tmp/geomr-inpaint-eval")
    p.add_argument("--perlin", type=int, default=3, help="Perlin masks per panorama")
    p.add_argument("--stitch", type=int, default=2, help="stitching-coverage masks per panorama")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--limit", type=int, default=0, help="first N panoramas only (0 = all)")
    p.add_argument("--env-eval", default="",
                   help="a `geomr env-eval` output folder: its *_coverage.png stitching masks of "
                        "paths that leave holes (< 95 %% seen) are scored too")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    work = os.path.join(a.out, "work")
    os.makedirs(work, exist_ok=True)
    rng = np.random.default_rng(a.seed)

    cases, grid_rows = [], []
    files = pd.list_panoramas(a.dev)
    if a.limit:
        files = files[:a.limit]
    for fi, f in enumerate(files):
        truth = pd.load_hdr_rgb(f)
        h, w = truth.shape[:2]
        name = os.path.splitext(os.path.basename(f))[0]
        kinds = ["perlin"] * a.perlin + ["stitching"] * a.stitch
        env_masks = {}
        if a.env_eval:
            for cov_file in sorted(glob.glob(os.path.join(a.env_eval, name + "_*_coverage.png"))):
                cov = cv2.imread(cov_file, cv2.IMREAD_GRAYSCALE)
                cov = cv2.resize(cov, (w, h), interpolation=cv2.INTER_LINEAR)
                if (cov >= 128).mean() < 0.95:
                    env_masks[len(kinds)] = (cov >= 128).astype(np.float32)
                    kinds.append("env_eval")
        for ki, kind in enumerate(kinds):
            if kind == "perlin":
                mask = pd.perlin_mask(rng, 0.3, 0.6, h, w)
            elif kind == "stitching":
                mask = pd.stitching_mask(rng, h, w)
            else:
                mask = env_masks[ki]
            known = mask > 0.5
            mask_path = os.path.join(work, f"{name}_{ki}_mask.png")
            cv2.imwrite(mask_path, (known * 255).astype(np.uint8))
            case = {"panorama": os.path.basename(f), "mask": kind,
                    "hole_share": float(1 - known.mean()), "methods": {}}
            results = {}
            for method, flags in METHODS.items():
                out_path = os.path.join(work, f"{name}_{ki}_{method}.exr")
                cmd = [a.geomr, "inpaint", f, "--mask", mask_path, "--out", out_path, "--quiet",
                       "--model", a.model] + flags
                t0 = time.time()
                subprocess.run(cmd, check=True)
                res = pd.load_hdr_rgb(out_path)
                results[method] = res
                case["methods"][method] = scores(truth, res, known)
                case["methods"][method]["wall_s"] = time.time() - t0
            cases.append(case)
            print(f"{name} {kind} holes {case['hole_share']:.2f}: " + ", ".join(
                f"{m} {v['psnr_db']:.2f} dB / {v['ssim']:.3f}" for m, v in case["methods"].items()),
                flush=True)
            if ki == 0 or ki == a.perlin:  # one Perlin and one stitching row per panorama
                s = 0.18 / np.exp(np.mean(np.log(np.maximum(truth @ pd.LUM_WEIGHTS,
                                                            pd.LUM_FLOOR))))
                masked = truth * known[..., None]
                tiles = [display(masked, s), cv2.cvtColor((known * 255).astype(np.uint8),
                                                          cv2.COLOR_GRAY2BGR),
                         display(results["network"], s), display(results["pullpush"], s),
                         display(truth, s)]
                grid_rows.append(np.concatenate(
                    [cv2.resize(t, (384, 192), interpolation=cv2.INTER_AREA) for t in tiles], 1))

    summary = {}
    for kind in ["perlin", "stitching", "env_eval", "all"]:
        sel = [c for c in cases if kind == "all" or c["mask"] == kind]
        if not sel:
            continue
        summary[kind] = {"cases": len(sel), "mean_hole_share": float(np.mean([c["hole_share"] for c in sel]))}
        for method in METHODS:
            summary[kind][method] = {
                "psnr_db": float(np.mean([c["methods"][method]["psnr_db"] for c in sel])),
                "ssim": float(np.mean([c["methods"][method]["ssim"] for c in sel]))}
        for method in ["network"]:
            summary[kind][method + "_minus_pullpush"] = {
                "psnr_db": summary[kind][method]["psnr_db"] - summary[kind]["pullpush"]["psnr_db"],
                "ssim": summary[kind][method]["ssim"] - summary[kind]["pullpush"]["ssim"],
                "cases_network_better_psnr": int(sum(
                    c["methods"][method]["psnr_db"] > c["methods"]["pullpush"]["psnr_db"] for c in sel))}
    report = {"dev_folder": os.path.abspath(a.dev), "model": os.path.abspath(a.model),
              "seed": a.seed, "domain": "tone t = ln(1 + s x) / ln(6401), s from known pixels",
              "summary": summary, "cases": cases}
    with open(os.path.join(a.out, "report.json.tmp"), "w") as fh:
        json.dump(report, fh, indent=2)
    os.replace(os.path.join(a.out, "report.json.tmp"), os.path.join(a.out, "report.json"))
    header = np.full((28, grid_rows[0].shape[1], 3), 255, np.uint8)
    for i, label in enumerate(["input (holes black)", "mask (white = known)", "network",
                               "pull-push", "truth"]):
        cv2.putText(header, label, (i * 384 + 8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1,
                    cv2.LINE_AA)
    cv2.imwrite(os.path.join(a.out, "grid.png"), np.concatenate([header] + grid_rows, 0))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    sys.exit(main())
