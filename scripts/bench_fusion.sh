#!/usr/bin/env bash
# GeoMR `geomr fuse` against Open3D's ScalableTSDFVolume on the same 7-Scenes frames, side by side
# in one run: ms per frame (integration only, and whole run), peak memory, mesh-to-mesh distance.
#   scripts/bench_fusion.sh [SOURCE] [OUT_DIR]
# Environment: VOXEL (0.01 m), TRUNC (0.04 m), MAX_DEPTH (4 m), THREADS (2), REPEATS (3),
# GEOMR (build/apps/geomr), FRAMES (0 = all). Needs python3-open3d (/usr/bin/python3).
# The two programs run alternately REPEATS times and the medians are reported, so that load from
# other processes hits both alike; the load average is printed before and after, with both
# programs' versions and thread settings, and every run's numbers are kept in bench_fusion.json.
# Open3D runs with its default configuration: OpenMP's default wait policy, and OMP_NUM_THREADS
# set only when THREADS is below the machine's core count. Run it on an otherwise idle machine.
set -euo pipefail
cd "$(dirname "$0")/.."
src=${1:-../shared/data/rgbd/7scenes-redkitchen}
out=${2:-build/bench_fusion}
voxel=${VOXEL:-0.01}
trunc=${TRUNC:-0.04}
max_depth=${MAX_DEPTH:-4.0}
threads=${THREADS:-2}
repeats=${REPEATS:-3}
frames=${FRAMES:-0}
geomr=${GEOMR:-build/apps/geomr}
py=/usr/bin/python3
[[ -x $geomr ]] || { echo "bench_fusion: build geomr first ($geomr)" >&2; exit 2; }
$py -c 'import open3d' 2>/dev/null ||
  { echo "bench_fusion: needs Open3D: apt-get install --no-install-recommends python3-open3d" >&2; exit 2; }
mkdir -p "$out"
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
cores=$(nproc)
omp=()
((threads < cores)) && omp=(env OMP_NUM_THREADS="$threads")
range=()
[[ $frames != 0 ]] && range=(--frames "0:$frames")

for ((i = 1; i <= repeats; i++)); do
  echo "bench_fusion: run $i of $repeats" >&2
  /usr/bin/time -f '%e %M' -o "$out/geomr_time_$i.txt" \
    "$geomr" fuse "$src" --out "$out/geomr.ply" --stats "$out/geomr_$i.json" --voxel "$voxel" \
    --trunc "$trunc" --max-depth "$max_depth" --threads "$threads" "${range[@]}" -q
  "${omp[@]}" /usr/bin/time -f '%e %M' -o "$out/open3d_time_$i.txt" \
    $py tools/bench_fusion/open3d_fuse.py "$src" --out "$out/open3d.ply" --voxel "$voxel" \
    --trunc "$trunc" --max-depth "$max_depth" --frames "$frames" >"$out/open3d_$i.json"
done
$py tools/bench_fusion/mesh_distance.py "$out/geomr.ply" "$out/open3d.ply" >"$out/distance.json"
load_after=$(cut -d' ' -f1-3 /proc/loadavg)
geomr_version="GeoMR $("$geomr" --version)"
open3d_version=$($py -c 'import open3d; print(open3d.__version__)')

$py - "$out" "$repeats" "$voxel" "$trunc" "$threads" "$load_before" "$load_after" \
  "$geomr_version" "$open3d_version" "$cores" "${omp[*]:-default}" <<'PY'
import json, statistics, sys
out, repeats = sys.argv[1], int(sys.argv[2])
load_before, load_after, geomr_version, open3d_version, cores, omp = sys.argv[6:12]
def load(tool):
    runs = []
    for i in range(1, repeats + 1):
        s = json.load(open(f"{out}/{tool}_{i}.json"))
        wall, rss_kb = open(f"{out}/{tool}_time_{i}.txt").read().split()
        runs.append({"integrate": s["ms_per_frame"]["integrate"],
                     "total": 1e3 * float(wall) / s["frames"],
                     "peak_rss_mib": int(rss_kb) / 1024.0,
                     "triangles": s["mesh"]["triangles"], "frames": s["frames"],
                     "extract_ms": s["mesh"]["extract_ms"]})
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    med["integrate_runs"] = [round(r["integrate"], 2) for r in runs]
    med["runs"] = runs
    return med
g, o = load("geomr"), load("open3d")
d = json.load(open(f"{out}/distance.json"))
result = {"voxel_m": float(sys.argv[3]), "trunc_m": float(sys.argv[4]), "threads": int(sys.argv[5]),
          "frames": g["frames"], "geomr": g, "open3d": o,
          "speedup_integrate": o["integrate"] / g["integrate"],
          "speedup_total": o["total"] / g["total"], "distance_m": d,
          "machine": {"cores": int(cores), "load_average_before": load_before,
                      "load_average_after": load_after},
          "versions": {"geomr": geomr_version, "open3d": open3d_version},
          "thread_settings": {"geomr": f"--threads {sys.argv[5]}",
                              "open3d": "OpenMP defaults" if omp == "default" else omp}}
json.dump(result, open(f"{out}/bench_fusion.json", "w"), indent=2)
mm = lambda x: f"{1e3 * x:.2f} mm"
rows = [
    "| | GeoMR `geomr fuse` | Open3D ScalableTSDFVolume |",
    "| --- | --- | --- |",
    f"| integrate, ms per frame (median of {repeats}) | {g['integrate']:.1f} | {o['integrate']:.1f} |",
    f"| integrate, every run | {g['integrate_runs']} | {o['integrate_runs']} |",
    f"| whole run incl. reading and meshing, ms per frame | {g['total']:.1f} | {o['total']:.1f} |",
    f"| mesh extraction, ms | {g['extract_ms']:.0f} | {o['extract_ms']:.0f} |",
    f"| peak RSS, MiB | {g['peak_rss_mib']:.0f} | {o['peak_rss_mib']:.0f} |",
    f"| triangles | {g['triangles']} | {o['triangles']} |",
]
print(f"{geomr_version}, Open3D {open3d_version}; {cores} cores, load average {load_before} "
      f"before, {load_after} after; GeoMR --threads {sys.argv[5]}, Open3D "
      f"{result['thread_settings']['open3d']}")
print("\n".join(rows))
print(f"\nintegrate speed-up {result['speedup_integrate']:.2f}x, whole run {result['speedup_total']:.2f}x "
      f"({g['frames']} frames, voxel {sys.argv[3]} m, truncation {sys.argv[4]} m, {sys.argv[5]} threads)")
for name, key in (("GeoMR -> Open3D", "a_to_b"), ("Open3D -> GeoMR", "b_to_a")):
    x = d[key]
    print(f"{name}: mean {mm(x['mean'])}, median {mm(x['median'])}, p95 {mm(x['p95'])}, "
          f"within 1 cm {100 * x['within_1cm']:.1f} %")
PY
