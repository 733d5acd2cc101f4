sinew_library(sinew_solver DEPS sinew_model)
