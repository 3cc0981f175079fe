// Mesh files of scene `mesh:` entries: glTF 2.0 JSON (tinygltf, then GeoMR's accessor and
// node-graph checks), read by loadMesh() (mesh/mesh.hpp).

#include "fuzz_support.hpp"
#include "geomr/mesh/mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("mesh.gltf", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_mesh_gltf", [&] { geomr::loadMesh(path); });
  return 0;
}
