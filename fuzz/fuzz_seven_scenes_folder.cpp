// 7-Scenes / 3DMatch folders through openSource(): the input is frame-000000.pose.txt, then
// (after a kPartSeparator line) camera-intrinsics.txt, absent when there is no separator. The
// folder holds one valid 8 x 6 frame; its pose is read when the frame is decoded.

#include "fuzz_support.hpp"

namespace {

const std::filesystem::path& folder() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = geomr::fuzz::scratchDir() / "7scenes";
    geomr::fuzz::writeTinyFrame(d / "frame-000000.color.png", d / "frame-000000.depth.png");
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = geomr::fuzz::splitParts(data, size, 2);
  geomr::fuzz::writeBytes(folder() / "frame-000000.pose.txt", parts[0]);
  geomr::fuzz::writeOrRemove(folder() / "camera-intrinsics.txt",
                             parts.size() > 1 ? &parts[1] : nullptr);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_seven_scenes_folder",
                                     [&] { geomr::fuzz::readSource(folder().string(), 4); });
  return 0;
}
