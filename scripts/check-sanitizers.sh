#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer (issue 20, item 3).
#   scripts/check-sanitizers.sh          configure build-asan/ if needed, build, run ctest
#   GEOMR_ASAN_BUILD_DIR=dir JOBS=n      another build folder, another job count (default nproc)
# RelWithDebInfo with -fsanitize=address,undefined (GCC or Clang). Every sanitizer report stops the
# test that made it (halt_on_error) and fails the run, and so does every leak, except the leaks in
# system libraries listed with their reasons in scripts/lsan.supp. Not part of .ci/run: the build
# alone takes about 45 minutes on a 2-core machine (docs/reliability.md gives the figures).
set -euo pipefail

cd "$(dirname "$0")/.."
root=$(pwd)
build_dir=${GEOMR_ASAN_BUILD_DIR:-build-asan}
jobs=${JOBS:-$(nproc)}
flags="-fsanitize=address,undefined -fno-omit-frame-pointer"

export ASAN_OPTIONS=halt_on_error=1:detect_leaks=1
# print_suppressions=0: the CLI tests count the lines geomr writes to stderr.
export LSAN_OPTIONS=suppressions=$root/scripts/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
# Mesa's EGL unloads its DRI driver (llvmpipe) in eglTerminate, before LeakSanitizer's check at
# exit: the blocks the driver's globals still point to then look leaked, from an "unknown
# module" that no suppression can name. Preloaded, the driver stays mapped and its blocks stay
# reachable (nothing is hidden: a real leak elsewhere is still reported). The ASan runtime is
# then not first in the library list, which it checks for by default. Only ctest runs with this,
# not the build.
dri=/usr/lib/x86_64-linux-gnu/dri/swrast_dri.so
preload=()
if [[ -f $dri ]]; then
  preload=(env "LD_PRELOAD=$dri${LD_PRELOAD:+:$LD_PRELOAD}"
           "ASAN_OPTIONS=$ASAN_OPTIONS:verify_asan_link_order=0")
fi

start=$(date +%s)
if [[ ! -f $build_dir/build.ninja ]]; then
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DGEOMR_BUILD_BENCHMARKS=OFF \
    "-DCMAKE_C_FLAGS=$flags" "-DCMAKE_CXX_FLAGS=$flags" \
    "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" \
    "-DCMAKE_SHARED_LINKER_FLAGS=-fsanitize=address,undefined" >/dev/null
fi
# Test discovery runs the test programs at build time: same sanitizer settings as the run.
cmake --build "$build_dir" -j "$jobs"
built=$(date +%s)
echo "check-sanitizers: build $((built - start)) s" >&2

status=0
(cd "$build_dir" && "${preload[@]}" ctest --output-on-failure -j "$jobs") || status=$?
end=$(date +%s)
echo "check-sanitizers: ctest $((end - built)) s, exit $status" >&2
exit "$status"
