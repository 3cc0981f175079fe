// main() of every GeoMR benchmark: glibc's allocator tuned as the geomr binary tunes it, so that
// GeoMR and its references (OpenCV) are timed under the same memory behaviour.

#include <benchmark/benchmark.h>

#include "allocator_tuning.hpp"

int main(int argc, char** argv) {
  geomr::tuneAllocatorForFrames();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
