#!/usr/bin/env bash
# GeoMR set-up on Debian 12: install the missing Debian packages, configure and build (Release).
#   scripts/setup.sh demo   set up, build, run `geomr demo` on the bundled data
#   scripts/setup.sh test   set up, build, run the whole test suite (ctest)
#   scripts/setup.sh build  set up and build only
# Idempotent: packages already present are not touched and apt stays silent.
set -euo pipefail

cd "$(dirname "$0")/.."
action=${1:-build}
build_dir=${GEOMR_BUILD_DIR:-build}

# Exactly what GeoMR builds against (see README "Dependencies").
packages=(
  build-essential cmake pkg-config git
  libopencv-dev libopencv-contrib-dev   # images, I/O, ximgproc, rgbd, dnn
  libpcl-dev                            # organised clouds, planes, normal baselines
  libopenvdb-dev libtbb-dev             # TSDF fusion
  libceres-dev libeigen3-dev            # robust fits, light estimation
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri  # headless OpenGL 4.5
  libopenni2-dev                        # sensors and .oni recordings
  libturbojpeg0-dev                     # colour JPEGs with libjpeg's corruption warnings
  libyaml-cpp-dev libtinygltf-dev libtinyobjloader-dev  # scene files, glTF / OBJ meshes
  libcli11-dev nlohmann-json3-dev       # command line, JSON reports
  libgtest-dev libgmock-dev libbenchmark-dev  # tests and benchmarks
)

missing=()
for p in "${packages[@]}"; do
  [[ $p == \#* ]] && continue
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

jobs=$(nproc)
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build_dir" -j "$jobs" -- --no-print-directory

case "$action" in
  build) ;;
  demo) "$build_dir/apps/geomr" demo ;;
  test) (cd "$build_dir" && ctest --output-on-failure -j "$jobs") ;;
  *) echo "setup: unknown action '$action' (expected demo, test or build)" >&2; exit 2 ;;
esac
