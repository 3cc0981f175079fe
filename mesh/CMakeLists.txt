# Triangle meshes: procedural primitives and mesh files (PLY, OBJ, glTF), shared by fusion and
# the renderer. tinygltf and tinyobjloader stay private.
geomr_module(mesh
  SOURCES
    src/mesh.cpp
    src/mesh_io.cpp
    src/ply.cpp
    src/mesh_writers.cpp
  PUBLIC_DEPENDS
    geomr::core
  PRIVATE_DEPENDS
    TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader)
