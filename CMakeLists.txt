cmake_minimum_required(VERSION 3.22)
# C is needed: PCL's config pulls VTK, whose MPI target needs FindMPI's C part.
project(geomr VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GEOMR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GEOMR_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GeomrDependencies)
include(GeomrTarget)
include(GeomrEmbed)

# Repository data used by `geomr demo` and the tests (overridable at run time).
set(GEOMR_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data" CACHE PATH "Bundled data folder")

add_subdirectory(core)
add_subdirectory(sources)
add_subdirectory(conditioning)
add_subdirectory(normals)
add_subdirectory(mesh)
add_subdirectory(fusion)
add_subdirectory(gl)
add_subdirectory(gbuffer)
add_subdirectory(lighting)
add_subdirectory(environment)
add_subdirectory(pipeline)
add_subdirectory(apps)

if(GEOMR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GEOMR_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
