// 7-Scenes pose files and --extrinsics calibration files: a 4 x 4 camera-to-world (or
// depth-to-colour) matrix as text, read by readTransformFile() (the reader FileListSource uses
// for frame-XXXXXX.pose.txt).

#include "fuzz_support.hpp"
#include "geomr/sources/frame_source.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("frame-000000.pose.txt", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_pose_file", [&] { geomr::readTransformFile(path); });
  return 0;
}
