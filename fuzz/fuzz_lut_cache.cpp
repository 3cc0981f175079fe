// The lookup-texture cache files of `geomr env --method lut` (~/.cache/geomr/*.geomrlut), read
// by LookupTexture::load() (environment/lookup_texture.hpp).

#include "fuzz_support.hpp"
#include "geomr/environment/lookup_texture.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("lut.geomrlut", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_lut_cache", [&] { geomr::LookupTexture::load(path); });
  return 0;
}
