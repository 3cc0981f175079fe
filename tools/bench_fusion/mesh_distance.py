#!/usr/bin/python3
"""Distance between two meshes both ways: points sampled uniformly on one mesh's surface, their
distance to the other mesh's surface (Open3D RaycastingScene). Prints one JSON object with the
mean, median, 95th percentile and the share within 1 cm for each direction, in metres.
"""
import argparse
import json

import numpy as np
import open3d as o3d


def one_way(src, dst, samples, seed):
    o3d.utility.random.seed(seed)
    points = np.asarray(src.sample_points_uniformly(number_of_points=samples).points)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(dst))
    d = scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()
    return {"mean": float(d.mean()), "median": float(np.median(d)),
            "p95": float(np.percentile(d, 95)), "within_1cm": float((d < 0.01).mean()),
            "samples": int(len(d))}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--samples", type=int, default=300000)
    args = ap.parse_args()
    a = o3d.io.read_triangle_mesh(args.a)
    b = o3d.io.read_triangle_mesh(args.b)
    print(json.dumps({"a_to_b": one_way(a, b, args.samples, 1),
                      "b_to_a": one_way(b, a, args.samples, 2)}))


if __name__ == "__main__":
    main()
