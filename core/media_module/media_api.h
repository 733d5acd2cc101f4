#pragma once
// The table of functions libsinew_media.so hands to core/media.cc (one build: both sides are
// compiled together, so the table's layout needs no versioning beyond its size check).

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace sinew {
namespace media {

struct ModuleApi {
  size_t size;  // sizeof(ModuleApi) as the module was compiled
  cv::Mat (*read_image)(const std::string& path, int flags);
  bool (*write_image)(const std::string& path, const cv::Mat& image, const std::vector<int>& params);
  bool (*encode_image)(const std::string& ext, const cv::Mat& image,
                       std::vector<unsigned char>* bytes, const std::vector<int>& params);
  // Videos: an opaque reader or writer, created and destroyed by the module.
  void* (*reader_new)();
  void (*reader_delete)(void* reader);
  bool (*reader_open)(void* reader, const std::string& path);
  bool (*reader_is_opened)(const void* reader);
  double (*reader_get)(const void* reader, int property);
  bool (*reader_grab)(void* reader);
  bool (*reader_read)(void* reader, cv::Mat* frame);
  void (*reader_release)(void* reader);
  void* (*writer_new)();
  void (*writer_delete)(void* writer);
  bool (*writer_open)(void* writer, const std::string& path, int fourcc, double fps, cv::Size size,
                      bool color);
  bool (*writer_is_opened)(const void* writer);
  void (*writer_write)(void* writer, const cv::Mat& frame);
  void (*writer_release)(void* writer);
  void (*named_window)(const std::string& name, int flags);
  void (*show_image)(const std::string& window, const cv::Mat& image);
  int (*wait_key)(int delay_ms);
  void (*destroy_all_windows)();
};

}  // namespace media
}  // namespace sinew

// The module's one exported symbol.
extern "C" const sinew::media::ModuleApi* sinew_media_module_api();
