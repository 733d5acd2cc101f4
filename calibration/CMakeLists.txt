# OpenCV without imgcodecs, videoio and highgui: those are reached through core/media.h.
sinew_library(sinew_calibration DEPS sinew_core Ceres::ceres opencv_core opencv_imgproc
                                     opencv_calib3d opencv_features2d opencv_video)
