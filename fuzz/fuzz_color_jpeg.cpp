// colour JPEG (7-Scenes, SUN, Redwood frames), decoded with GeoMR's checks by readColorImage()
// (core/image_io.hpp). The file name's extension is only a name: OpenCV picks the decoder from the
// bytes.

#include "fuzz_support.hpp"
#include "geomr/core/image_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("color.jpg", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_color_jpeg", [&] { geomr::readColorImage(path); });
  return 0;
}
