// Open3D PinholeCameraIntrinsic JSON (Redwood camera_intrinsic.json, --color-intrinsics x.json).

#include "fuzz_support.hpp"
#include "geomr/sources/frame_source.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("camera_intrinsic.json", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_intrinsics_json",
                                     [&] { geomr::readIntrinsicsFile(path); });
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_intrinsics_json",
                                     [&] { geomr::readIntrinsicsFile(path, 640, 480); });
  return 0;
}
