#!/usr/bin/python3
"""Open3D ScalableTSDFVolume over a 7-Scenes folder: the reference of scripts/bench_fusion.sh.

Same inputs as `geomr fuse`: raw depth (uint16 mm), colour treated as registered to depth,
depth-camera intrinsics from camera-intrinsics.txt, camera-to-world poses inverted to Open3D's
world-to-camera extrinsics. Prints one JSON object (timings, peak memory, mesh size).
"""
import argparse
import glob
import json
import os
import resource
import time

import numpy as np
import open3d as o3d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("source")
    ap.add_argument("--out", required=True)
    ap.add_argument("--voxel", type=float, default=0.01)
    ap.add_argument("--trunc", type=float, default=0.04)
    ap.add_argument("--max-depth", type=float, default=4.0)
    ap.add_argument("--frames", type=int, default=0, help="first N frames (0: all)")
    a = ap.parse_args()

    k = np.loadtxt(os.path.join(a.source, "camera-intrinsics.txt"))
    depths = sorted(glob.glob(os.path.join(a.source, "frame-*.depth.png")))
    if a.frames:
        depths = depths[: a.frames]
    first = o3d.io.read_image(depths[0])
    h, w = np.asarray(first).shape
    intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, k[0, 0], k[1, 1], k[0, 2], k[1, 2])
    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=a.voxel, sdf_trunc=a.trunc,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8)

    read_s = integrate_s = 0.0
    for path in depths:
        stem = path[: -len(".depth.png")]
        t0 = time.perf_counter()
        color = o3d.io.read_image(stem + ".color.jpg")
        depth = o3d.io.read_image(path)
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            color, depth, depth_scale=1000.0, depth_trunc=a.max_depth,
            convert_rgb_to_intensity=False)
        pose = np.loadtxt(stem + ".pose.txt")
        t1 = time.perf_counter()
        volume.integrate(rgbd, intrinsic, np.linalg.inv(pose))
        t2 = time.perf_counter()
        read_s += t1 - t0
        integrate_s += t2 - t1
    t0 = time.perf_counter()
    mesh = volume.extract_triangle_mesh()
    extract_s = time.perf_counter() - t0
    o3d.io.write_triangle_mesh(a.out, mesh, write_ascii=False)
    n = len(depths)
    print(json.dumps({
        "frames": n,
        "ms_per_frame": {"read": 1e3 * read_s / n, "integrate": 1e3 * integrate_s / n},
        "mesh": {"vertices": len(mesh.vertices), "triangles": len(mesh.triangles),
                 "extract_ms": 1e3 * extract_s},
        "memory": {"peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024},
    }))


if __name__ == "__main__":
    main()
