// core/media.h: OpenCV's image and video libraries come in with the media module on first use,
// not with the program; through it images round-trip, and a bad $SINEW_MEDIA_MODULE is passed
// over for the module of this build. Each check runs in a child process of its own, whose first
// media call is the one under test.
#include "core/media.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/file.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

// Whether a file whose name contains `library` is mapped into this process.
bool Mapped(const std::string& library) {
  std::ifstream maps("/proc/self/maps");
  std::stringstream text;
  text << maps.rdbuf();
  return text.str().find(library) != std::string::npos;
}

// Runs `body` in a child process; its return value is the child's exit status (0: passed).
int InChild(const std::function<int()>& body) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    int code = 99;
    try {
      code = body();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "child: %s\n", e.what());
      code = 98;
    }
    ::_exit(code);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 97;
}

TEST(Media, ModuleAndOpenCvCodecsLoadOnFirstUse) {
  testing::TempDir tmp;
  const std::string png = tmp.File("ramp.png");
  const int code = InChild([&] {
    if (Mapped("libsinew_media") || Mapped("libopencv_imgcodecs")) return 1;
    cv::Mat ramp(4, 8, CV_16UC1);
    for (int y = 0; y < ramp.rows; ++y)
      for (int x = 0; x < ramp.cols; ++x) ramp.at<uint16_t>(y, x) = uint16_t(1000 * x + 7 * y);
    if (!media::WriteImage(png, ramp)) return 2;
    if (!Mapped("libsinew_media") || !Mapped("libopencv_imgcodecs")) return 3;
    const cv::Mat back = media::ReadImage(png, cv::IMREAD_UNCHANGED);
    if (back.type() != CV_16UC1 || cv::norm(back, ramp, cv::NORM_INF) != 0) return 4;
    std::vector<unsigned char> bytes;
    if (!media::EncodeImage(".png", ramp, &bytes) || bytes.size() < 8 || bytes[1] != 'P')
      return 5;
    if (!media::ReadImage(tmp.File("missing.png"), cv::IMREAD_UNCHANGED).empty()) return 6;
    return 0;
  });
  EXPECT_EQ(code, 0) << "1: loaded before use, 2: write failed, 3: not loaded after use, "
                        "4: round trip differs, 5: encode failed, 6: a missing file read";
}

TEST(Media, BadModulePathInTheEnvironmentIsPassedOver) {
  testing::TempDir tmp;
  const std::string bogus = tmp.File("libsinew_media.so");
  WriteFileAtomic(bogus, "not a shared library\n");
  const int code = InChild([&] {
    ::setenv("SINEW_MEDIA_MODULE", bogus.c_str(), 1);
    const std::string path = media::ModulePath();
    return path.empty() || path == bogus ? 1 : 0;
  });
  EXPECT_EQ(code, 0);
}

}  // namespace
}  // namespace sinew
