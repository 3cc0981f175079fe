# TSDF fusion on OpenVDB: projective integration, ray casting, marching cubes. OpenVDB and TBB
# stay private: no public header includes them.
geomr_module(fusion
  SOURCES
    src/tsdf_volume.cpp
  PUBLIC_DEPENDS
    geomr::mesh geomr::core
  PRIVATE_DEPENDS
    OpenVDB::openvdb TBB::tbb)
