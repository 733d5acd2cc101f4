sinew_library(sinew_calibration DEPS sinew_core Ceres::ceres ${OpenCV_LIBS})
