// 16-bit depth PNG (7-Scenes, TUM, Redwood, SUN frames), decoded with GeoMR's checks by
// readDepthImage16() (core/image_io.hpp). The file name's extension is only a name: OpenCV picks
// the decoder from the bytes.

#include "fuzz_support.hpp"
#include "geomr/core/image_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("depth.png", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_depth_png", [&] { geomr::readDepthImage16(path); });
  return 0;
}
