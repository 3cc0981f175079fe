// Mesh files of scene `mesh:` entries: Wavefront OBJ (tinyobjloader after GeoMR's face-index
// check), read by loadMesh() (mesh/mesh.hpp).

#include "fuzz_support.hpp"
#include "geomr/mesh/mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("mesh.obj", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_mesh_obj", [&] { geomr::loadMesh(path); });
  return 0;
}
