// Mesh files of scene `mesh:` entries: PLY (ascii and binary), through readPly() and the mesh
// validation of loadMesh(), read by loadMesh() (mesh/mesh.hpp).

#include "fuzz_support.hpp"
#include "geomr/mesh/mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("mesh.ply", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_mesh_ply", [&] { geomr::loadMesh(path); });
  return 0;
}
