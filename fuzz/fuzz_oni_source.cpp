// `.oni` recordings end to end: openSource() (container check, then OpenNI2's libOniFile) and
// every frame decoded. A crash inside libOniFile on a file the container check accepted is
// GeoMR's to prevent (issue 20).

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("recording.oni", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_oni_source", [&] { geomr::fuzz::readSource(path, 64); });
  return 0;
}
