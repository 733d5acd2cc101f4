#pragma once
// Image files, video files and windows: OpenCV's imgcodecs, videoio and highgui, reached through
// a module loaded on first use (libsinew_media.so, core/media_module/).
//
// Those three OpenCV libraries bring about 250 shared libraries with them (FFmpeg, GDAL, GDCM,
// Qt, …). Linked into every sinew program, the dynamic loader spent 0.2 s on them at each start,
// ten times the rest; most commands (train, solve, eval, farm) never touch an image. Linked into
// the module only, a program pays for them once, when it first reads or writes an image.
//
// The functions mirror OpenCV's (cv::imread, cv::imwrite, cv::imencode, cv::VideoCapture,
// cv::VideoWriter, cv::namedWindow, cv::imshow, cv::waitKey) and take OpenCV's flag and property
// constants (cv::IMREAD_*, cv::IMWRITE_*, cv::CAP_PROP_*, cv::WINDOW_*), which are header
// enums. They throw cv::Exception where OpenCV does, and std::runtime_error naming the places
// looked in when the module cannot be loaded (a broken installation).
//
// The module is looked for, in order: $SINEW_MEDIA_MODULE; beside the running program; in
// ../lib/sinew/ from it; in PREFIX/lib/sinew/ (cmake --install); in the build tree it was built
// in. The first that loads and is of this build is used.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace sinew {
namespace media {

// cv::imread: an empty matrix when the file cannot be read or decoded.
cv::Mat ReadImage(const std::string& path, int flags);
// cv::imwrite: false when the file cannot be encoded or written.
bool WriteImage(const std::string& path, const cv::Mat& image, const std::vector<int>& params = {});
// cv::imencode into `bytes` (`ext` with its dot: ".png").
bool EncodeImage(const std::string& ext,
                 const cv::Mat& image,
                 std::vector<unsigned char>* bytes,
                 const std::vector<int>& params = {});

// cv::VideoWriter::fourcc.
constexpr int Fourcc(char c1, char c2, char c3, char c4) {
  return (c1 & 255) + ((c2 & 255) << 8) + ((c3 & 255) << 16) + ((c4 & 255) << 24);
}

// cv::VideoCapture on a file, with FFmpeg when OpenCV has it (other backends print noise for
// files that are not videos).
class VideoReader {
 public:
  VideoReader();
  ~VideoReader();
  VideoReader(VideoReader&&) noexcept;
  VideoReader& operator=(VideoReader&&) noexcept;

  bool Open(const std::string& path);
  bool IsOpened() const;
  double Get(int property) const;
  bool Grab();
  bool Read(cv::Mat* frame);
  void Release();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// cv::VideoWriter.
class VideoWriter {
 public:
  VideoWriter();
  ~VideoWriter();
  VideoWriter(VideoWriter&&) noexcept;
  VideoWriter& operator=(VideoWriter&&) noexcept;

  bool Open(const std::string& path, int fourcc, double fps, cv::Size size, bool color);
  bool IsOpened() const;
  void Write(const cv::Mat& frame);
  void Release();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// highgui.
void NamedWindow(const std::string& name, int flags);
void ShowImage(const std::string& window, const cv::Mat& image);
int WaitKey(int delay_ms);
void DestroyAllWindows();

// Where the module was loaded from; loads it when no function has yet.
std::string ModulePath();

}  // namespace media
}  // namespace sinew
