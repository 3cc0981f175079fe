# geomr_module(NAME SOURCES ... DEPENDS ...): one library target per module folder,
# geomr_<name> with alias geomr::<name>, public headers in <module>/include.
function(geomr_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPENDS;PRIVATE_DEPENDS" ${ARGN})
  add_library(geomr_${name} STATIC ${ARG_SOURCES})
  add_library(geomr::${name} ALIAS geomr_${name})
  target_include_directories(geomr_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(geomr_${name} PUBLIC ${ARG_PUBLIC_DEPENDS} PRIVATE ${ARG_PRIVATE_DEPENDS})
  geomr_warnings(geomr_${name})
endfunction()

function(geomr_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
endfunction()
