// Redwood / Open3D folders through openSource(): the input is trajectory.log, then (after a
// kPartSeparator line) camera_intrinsic.json, absent when there is no separator. The folder holds
// two valid 8 x 6 frames in color/ and depth/, so a trajectory of two poses is accepted.

#include "fuzz_support.hpp"

namespace {

const std::filesystem::path& folder() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = geomr::fuzz::scratchDir() / "redwood";
    for (const char* name : {"000000.png", "000001.png"}) {
      geomr::fuzz::writeTinyFrame(d / "color" / name, d / "depth" / name);
    }
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = geomr::fuzz::splitParts(data, size, 2);
  geomr::fuzz::writeBytes(folder() / "trajectory.log", parts[0]);
  geomr::fuzz::writeOrRemove(folder() / "camera_intrinsic.json",
                             parts.size() > 1 ? &parts[1] : nullptr);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_redwood_folder",
                                     [&] { geomr::fuzz::readSource(folder().string(), 4); });
  return 0;
}
