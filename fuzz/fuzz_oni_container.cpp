// The `.oni` container check that runs before OpenNI2 sees a recording
// (sources/src/oni_container.hpp, a private header of the sources module).

#include "fuzz_support.hpp"
#include "oni_container.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("recording.oni", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_oni_container",
                                     [&] { geomr::detail::validateOniContainer(path); });
  return 0;
}
