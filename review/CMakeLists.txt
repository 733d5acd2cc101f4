sinew_library(sinew_review DEPS sinew_solver OpenEXR::OpenEXR)
