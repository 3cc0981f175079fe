// The `--config` file of `geomr condition`, YAML or JSON (apps/geomr/config_reader.cpp, linked
// in), read under both extensions.

#include "config_reader.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  for (const char* name : {"config.yaml", "config.json"}) {
    const std::string path = geomr::fuzz::inputFile(name, data, size);
    geomr::fuzz::expectOnlyGeomrErrors("fuzz_condition_config",
                                       [&] { geomr::cli::readConditionConfig(path); });
  }
  return 0;
}
