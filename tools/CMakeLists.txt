# Offline generators of the tables compiled into GeoMR (docs/design.md section 7).
find_package(Threads REQUIRED)

# ltc_fit: the linearly transformed cosine table of the GGX lobe (lighting/src/ltc_table.inc).
add_executable(ltc_fit ltc_fit/ltc_fit.cpp)
target_link_libraries(ltc_fit PRIVATE geomr::lighting Threads::Threads)
geomr_warnings(ltc_fit)
