sinew_library(sinew_core DEPS Eigen3::Eigen nlohmann_json::nlohmann_json OpenMeshCore
                              Threads::Threads opencv_core ${CMAKE_DL_LIBS})
# Image and video I/O and windows, loaded on first use (core/media.h).
add_subdirectory(media_module)
add_dependencies(sinew_core sinew_media)
target_compile_definitions(sinew_core PRIVATE
    SINEW_MEDIA_MODULE_BUILD_PATH="$<TARGET_FILE:sinew_media>"
    SINEW_MEDIA_MODULE_INSTALL_PATH="${CMAKE_INSTALL_PREFIX}/lib/sinew/libsinew_media.so")
