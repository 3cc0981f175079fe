// TUM trajectories (`t tx ty tz qx qy qz qw` lines): `geomr track --ground-truth`, evaluation
// inputs, read by readTumTrajectory().

#include "fuzz_support.hpp"
#include "geomr/core/trajectory.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("trajectory.txt", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_tum_trajectory",
                                     [&] { geomr::readTumTrajectory(path); });
  return 0;
}
