# libsinew_media.so: OpenCV's imgcodecs, videoio and highgui for core/media.h, which loads it on
# first use. Beside the sinew program at the top of the build tree, where core/media.cc looks.
add_library(sinew_media MODULE media_module.cc)
target_include_directories(sinew_media PRIVATE ${SINEW_SOURCE_DIR})
target_link_libraries(sinew_media PRIVATE opencv_core opencv_imgcodecs opencv_videoio
                                          opencv_highgui)
set_target_properties(sinew_media PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
                                             CXX_VISIBILITY_PRESET hidden)
# cmake --install: PREFIX/lib/sinew/, found from PREFIX/bin/sinew and from the installed Python
# module through the prefix compiled into core/media.cc.
install(TARGETS sinew_media LIBRARY DESTINATION lib/sinew)
