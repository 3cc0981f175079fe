// Equirectangular panoramas of `geomr inpaint` and `geomr ibl` (HDR, EXR, 8- and 16-bit
// pictures), read by readPanorama() (lighting/cubemap.hpp).

#include "fuzz_support.hpp"
#include "geomr/lighting/cubemap.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("panorama.hdr", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_panorama", [&] { geomr::readPanorama(path); });
  return 0;
}
