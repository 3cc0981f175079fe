// camera-intrinsics.txt (7-Scenes, --color-intrinsics / --depth-intrinsics text files): a 3 x 3
// camera matrix, read with and without the image size the caller knows.

#include "fuzz_support.hpp"
#include "geomr/sources/frame_source.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("camera-intrinsics.txt", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_intrinsics_txt",
                                     [&] { geomr::readIntrinsicsFile(path, 640, 480); });
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_intrinsics_txt",
                                     [&] { geomr::readIntrinsicsFile(path); });
  return 0;
}
