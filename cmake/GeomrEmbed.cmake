# geomr_embed_shaders(TARGET FUNCTION name FILES a.glsl ...): compiles the shader files into the
# target as a generated .cpp defining `std::string_view geomr::gl::<name>(std::string_view file)`,
# which returns the text of `file` (its base name) or an empty view. Editing a shader rebuilds it.
set(GEOMR_EMBED_SCRIPT ${CMAKE_CURRENT_LIST_DIR}/embed_files.cmake)

function(geomr_embed_shaders target)
  cmake_parse_arguments(ARG "" "FUNCTION" "FILES" ${ARGN})
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${ARG_FUNCTION}.cpp)
  set(abs_files)
  foreach(f ${ARG_FILES})
    list(APPEND abs_files ${CMAKE_CURRENT_SOURCE_DIR}/${f})
  endforeach()
  string(REPLACE ";" "|" file_arg "${abs_files}")
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DOUTPUT=${out} -DFUNCTION=${ARG_FUNCTION} "-DFILES=${file_arg}"
            -P ${GEOMR_EMBED_SCRIPT}
    DEPENDS ${abs_files} ${GEOMR_EMBED_SCRIPT}
    COMMENT "Embedding shaders of ${target}"
    VERBATIM)
  target_sources(${target} PRIVATE ${out})
endfunction()
