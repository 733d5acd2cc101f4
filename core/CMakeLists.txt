sinew_library(sinew_core DEPS Eigen3::Eigen nlohmann_json::nlohmann_json OpenMeshCore Threads::Threads)
