// libsinew_media.so: OpenCV's imgcodecs, videoio and highgui behind core/media.h's table. Loaded
// by core/media.cc on first use, so that programs that never touch an image do not load the ~250
// shared libraries these bring.
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/videoio/registry.hpp>

#include "core/media_module/media_api.h"

namespace sinew {
namespace media {
namespace {

cv::VideoCapture* Reader(void* r) { return static_cast<cv::VideoCapture*>(r); }
const cv::VideoCapture* Reader(const void* r) { return static_cast<const cv::VideoCapture*>(r); }
cv::VideoWriter* Writer(void* w) { return static_cast<cv::VideoWriter*>(w); }
const cv::VideoWriter* Writer(const void* w) { return static_cast<const cv::VideoWriter*>(w); }

const ModuleApi kApi = {
    sizeof(ModuleApi),
    [](const std::string& path, int flags) { return cv::imread(path, flags); },
    [](const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
      return cv::imwrite(path, image, params);
    },
    [](const std::string& ext, const cv::Mat& image, std::vector<unsigned char>* bytes,
       const std::vector<int>& params) { return cv::imencode(ext, image, *bytes, params); },
    []() -> void* { return new cv::VideoCapture(); },
    [](void* r) { delete Reader(r); },
    [](void* r, const std::string& path) {
      const int api =
          cv::videoio_registry::hasBackend(cv::CAP_FFMPEG) ? cv::CAP_FFMPEG : cv::CAP_ANY;
      return Reader(r)->open(path, api) && Reader(r)->isOpened();
    },
    [](const void* r) { return Reader(r)->isOpened(); },
    [](const void* r, int property) { return Reader(r)->get(property); },
    [](void* r) { return Reader(r)->grab(); },
    [](void* r, cv::Mat* frame) { return Reader(r)->read(*frame); },
    [](void* r) { Reader(r)->release(); },
    []() -> void* { return new cv::VideoWriter(); },
    [](void* w) { delete Writer(w); },
    [](void* w, const std::string& path, int fourcc, double fps, cv::Size size, bool color) {
      return Writer(w)->open(path, fourcc, fps, size, color);
    },
    [](const void* w) { return Writer(w)->isOpened(); },
    [](void* w, const cv::Mat& frame) { Writer(w)->write(frame); },
    [](void* w) { Writer(w)->release(); },
    [](const std::string& name, int flags) { cv::namedWindow(name, flags); },
    [](const std::string& window, const cv::Mat& image) { cv::imshow(window, image); },
    [](int delay_ms) { return cv::waitKey(delay_ms); },
    []() { cv::destroyAllWindows(); },
};

}  // namespace
}  // namespace media
}  // namespace sinew

extern "C" __attribute__((visibility("default"))) const sinew::media::ModuleApi*
sinew_media_module_api() {
  return &sinew::media::kApi;
}
