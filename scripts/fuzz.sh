#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ where missing or outdated and runs each for SECONDS.
#   scripts/fuzz.sh [SECONDS] [HARNESS...]   default 60 s, every harness (names without fuzz_) but
#                                            inpainting_model
#   GEOMR_FUZZ_BUILD_DIR=dir JOBS=n          another build folder, another job count (default nproc)
# The build folder (build-fuzz/) is configured with Clang, -DGEOMR_FUZZ=ON and the whole tree
# instrumented (-fsanitize=fuzzer-no-link,address,undefined, assertions on). Each harness starts
# from its seeds (fuzz/corpus/<harness>/, checked in, and build-fuzz/seeds/<harness>/, made from
# data/ and tests/data/ here) plus what earlier runs found (build-fuzz/corpus/<harness>/, where new
# inputs go) and runs with -max_total_time=SECONDS -rss_limit_mb=2048 -timeout=10. Crashes, leaks,
# timeouts and out-of-memory inputs land in build-fuzz/crashes/; the log of each harness in
# build-fuzz/logs/. The summary (executions, coverage from libFuzzer's last "cov:" line, result)
# goes to build-fuzz/fuzz-summary.txt; the script fails when any harness found something.
set -euo pipefail

cd "$(dirname "$0")/.."
root=$(pwd)
seconds=${1:-60}
shift || true
build=${GEOMR_FUZZ_BUILD_DIR:-build-fuzz}
jobs=${JOBS:-$(nproc)}
separator=$'\n--8<--\n'  # fuzz/fuzz_support.hpp, kPartSeparator

# inpainting_model (the ONNX file of `geomr inpaint --model`) is built but not run by default:
# OpenCV DNN's ONNX importer allocates what a model's shapes claim (8 GB from a 660-byte file
# within seconds), which GeoMR cannot bound short of parsing ONNX itself (docs/reliability.md).
all_harnesses=(
  pose_file intrinsics_txt intrinsics_json tum_trajectory seven_scenes_folder tum_folder
  redwood_folder depth_png depth_pgm color_jpeg color_png float_exr float_hdr panorama mask
  lut_cache scene_file condition_config mesh_ply mesh_obj mesh_gltf mesh_glb oni_container
  oni_source
)
harnesses=("$@")
((${#harnesses[@]})) || harnesses=("${all_harnesses[@]}")

if ! command -v clang++ >/dev/null || ! compgen -G "/usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a" >/dev/null; then
  echo "fuzz: needs Clang with libFuzzer (apt-get install clang libfuzzer-14-dev)" >&2
  exit 2
fi

# --- build -----------------------------------------------------------------------------------
if [[ ! -f $build/build.ninja ]]; then
  flags="-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer"
  CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DGEOMR_FUZZ=ON -DGEOMR_BUILD_TESTS=OFF -DGEOMR_BUILD_BENCHMARKS=OFF \
    "-DCMAKE_C_FLAGS=$flags" "-DCMAKE_CXX_FLAGS=$flags" \
    "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g" "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g" \
    "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" >/dev/null
fi
cmake --build "$build" -j "$jobs" --target geomr_fuzzers

export ASAN_OPTIONS=halt_on_error=1:detect_leaks=1
export LSAN_OPTIONS=suppressions=$root/scripts/lsan.supp
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1

# --- seeds made from the bundled data ----------------------------------------------------------
seeds=$build/seeds
rm -rf "$seeds"
"$build/fuzz/geomr_fuzz_seeds" "$root/data" "$seeds"
kitchen=data/rgbd/7scenes-redkitchen
copy_seed() {  # HARNESS FILE...
  local h=$1
  shift
  mkdir -p "$seeds/$h"
  cp "$@" "$seeds/$h/"
}
copy_seed pose_file "$kitchen/frame-000000.pose.txt" "$kitchen/frame-000015.pose.txt"
copy_seed intrinsics_txt "$kitchen/camera-intrinsics.txt"
mkdir -p "$seeds/seven_scenes_folder"
cp "$kitchen/frame-000000.pose.txt" "$seeds/seven_scenes_folder/pose-only.txt"
{ cat "$kitchen/frame-000003.pose.txt"; printf '%s' "$separator"; cat "$kitchen/camera-intrinsics.txt"; } \
  >"$seeds/seven_scenes_folder/pose-and-intrinsics.txt"
copy_seed oni_container data/rgbd/oni/*.oni
copy_seed oni_source data/rgbd/oni/*.oni
copy_seed inpainting_model tests/data/environment/identity_inpainting.onnx
copy_seed mask tests/data/environment/onnx_input_mask.png

# --- runs ------------------------------------------------------------------------------------
mkdir -p "$build/corpus" "$build/crashes" "$build/logs"
summary=$build/fuzz-summary.txt
{
  echo "# scripts/fuzz.sh $seconds: $(date -u '+%Y-%m-%d %H:%M UTC'), $(clang++ --version | head -1)"
  printf '%-20s %10s %8s %7s %7s %8s  %s\n' harness executions exec/s cov ft corpus result
} >"$summary"
failed=0
for h in "${harnesses[@]}"; do
  corpus=$build/corpus/$h
  mkdir -p "$corpus"
  dirs=("$corpus")
  [[ -d fuzz/corpus/$h ]] && dirs+=("fuzz/corpus/$h")
  [[ -d $seeds/$h ]] && dirs+=("$seeds/$h")
  log=$build/logs/$h.log
  echo "fuzz: $h for $seconds s" >&2
  rc=0
  "$build/fuzz/fuzz_$h" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
    -print_final_stats=1 -artifact_prefix="$build/crashes/$h-" "${dirs[@]}" >"$log" 2>&1 || rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$log" | tail -1)
  speed=$(sed -n 's/^stat::average_exec_per_sec: *\([0-9]*\).*/\1/p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+.* cov: ' "$log" | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")
  if ((rc == 0)); then
    result=ok
  else
    failed=1
    artifact=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$log" | tail -1)
    kind=$(grep -m1 -oE 'ERROR: (AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|libFuzzer): [a-zA-Z-]+|runtime error|unexpected .* escaped the reader' "$log" || echo "exit $rc")
    result="FAILED ($kind; ${artifact:-no artifact}; log $log)"
  fi
  printf '%-20s %10s %8s %7s %7s %8s  %s\n' "$h" "${runs:--}" "${speed:--}" "${cov:--}" \
    "${ft:--}" "${corp:--}" "$result" >>"$summary"
done
cat "$summary"
exit "$failed"
