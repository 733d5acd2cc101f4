file(GLOB cli_srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
add_executable(sinew ${cli_srcs})
target_link_libraries(sinew PRIVATE sinew_synth sinew_character sinew_farm CLI11::CLI11)
# The binary lives at the top of the build tree so scripts can call build/sinew.
set_target_properties(sinew PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# cmake --install: PREFIX/bin/sinew; its media module goes to PREFIX/lib/sinew/ (core/media.h).
install(TARGETS sinew RUNTIME DESTINATION bin)
