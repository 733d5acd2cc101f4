sinew_library(sinew_model DEPS sinew_capture)
