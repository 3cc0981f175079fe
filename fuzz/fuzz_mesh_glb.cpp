// Mesh files of scene `mesh:` entries: binary glTF 2.0 (.glb), read by loadMesh() (mesh/mesh.hpp).

#include "fuzz_support.hpp"
#include "geomr/mesh/mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("mesh.glb", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_mesh_glb", [&] { geomr::loadMesh(path); });
  return 0;
}
