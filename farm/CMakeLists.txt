sinew_library(sinew_farm DEPS sinew_solver)
