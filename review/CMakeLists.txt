find_package(ZLIB REQUIRED)
sinew_library(sinew_review DEPS sinew_solver OpenEXR::OpenEXR ZLIB::ZLIB)
