// The YAML scene file of `geomr render` (apps/geomr/scene_file.cpp, linked in): every key, value
// check, mesh entry (files resolved beside the scene file), conditioning and normals options.

#include "fuzz_support.hpp"
#include "scene_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("scene.yaml", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_scene_file", [&] { geomr::cli::readSceneFile(path); });
  return 0;
}
