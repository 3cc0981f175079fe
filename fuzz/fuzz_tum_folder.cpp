// TUM RGB-D folders through openSource(): the input is rgb.txt, depth.txt and groundtruth.txt
// joined by kPartSeparator lines (depth.txt empty and groundtruth.txt absent when their
// separators are missing). The folder holds one valid 8 x 6 frame as rgb/0.png and depth/0.png;
// the lists may name any file. At most 4 associated frames are decoded.

#include "fuzz_support.hpp"

namespace {

const std::filesystem::path& folder() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = geomr::fuzz::scratchDir() / "tum";
    geomr::fuzz::writeTinyFrame(d / "rgb/0.png", d / "depth/0.png");
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = geomr::fuzz::splitParts(data, size, 3);
  geomr::fuzz::writeBytes(folder() / "rgb.txt", parts[0]);
  geomr::fuzz::writeBytes(folder() / "depth.txt", parts.size() > 1 ? parts[1] : std::string());
  geomr::fuzz::writeOrRemove(folder() / "groundtruth.txt", parts.size() > 2 ? &parts[2] : nullptr);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_tum_folder",
                                     [&] { geomr::fuzz::readSource(folder().string(), 4); });
  return 0;
}
