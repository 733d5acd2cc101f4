#include "core/media.h"
#include "review/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

cv::Mat RandomPlate(int rows, int cols, int channels, uint64_t seed, double lo = 0, double hi = 1) {
  Random rng(seed);
  cv::Mat plate(rows, cols, CV_MAKETYPE(CV_32F, channels));
  float* p = plate.ptr<float>();
  for (size_t i = 0; i < plate.total() * channels; ++i)
    p[i] = static_cast<float>(rng.Uniform(lo, hi));
  return plate;
}

double MaxSrgbDifference(const cv::Mat& a, const cv::Mat& b) {
  EXPECT_EQ(a.type(), b.type());
  EXPECT_EQ(a.size(), b.size());
  double worst = 0;
  const float* pa = a.ptr<float>();
  const float* pb = b.ptr<float>();
  for (size_t i = 0; i < a.total() * a.channels(); ++i) {
    const double ea = LinearToSrgb(std::clamp(pa[i], 0.0f, 1.0f));
    worst = std::max(worst, std::abs(ea - LinearToSrgb(pb[i])));
  }
  return worst;
}

void ExpectThrowsNaming(const std::function<void()>& f, const std::string& path) {
  try {
    f();
    ADD_FAILURE() << "no InputError for " << path;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Srgb, KnownValues) {
  EXPECT_EQ(LinearToSrgb(0.0), 0.0);
  EXPECT_NEAR(LinearToSrgb(1.0), 1.0, 1e-12);
  EXPECT_NEAR(LinearToSrgb(0.5), 0.7354, 1e-4);
  EXPECT_NEAR(LinearToSrgb(0.18), 0.4614, 1e-4);     // mid grey
  EXPECT_NEAR(LinearToSrgb(0.001), 0.01292, 1e-12);  // linear toe
  EXPECT_NEAR(SrgbToLinear(0.7354), 0.5, 1e-4);
  EXPECT_NEAR(SrgbToLinear(0.04045), 0.04045 / 12.92, 1e-12);
  EXPECT_NEAR(SrgbToLinear(1.0), 1.0, 1e-12);
  // The two pieces meet (continuity to ~1e-7, a property of the published constants).
  EXPECT_NEAR(LinearToSrgb(0.0031308), LinearToSrgb(0.0031308 + 1e-12), 1e-7);
  EXPECT_NEAR(SrgbToLinear(0.04045 - 1e-12), SrgbToLinear(0.04045 + 1e-12), 1e-7);
}

TEST(Srgb, RoundTripAndMonotonic) {
  double previous = -1;
  for (int i = 0; i <= 10000; ++i) {
    const double x = i / 10000.0;
    const double s = LinearToSrgb(x);
    EXPECT_NEAR(SrgbToLinear(s), x, 1e-12);
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(x)), x, 1e-12);
    EXPECT_GT(s, previous);
    previous = s;
  }
  EXPECT_NEAR(LinearToSrgb(-0.25), -LinearToSrgb(0.25), 1e-15);
}

TEST(ImageIo, Png8RoundTripIsExactOnCodeValues) {
  testing::TempDir dir;
  for (const int channels : {1, 3}) {
    cv::Mat plate(8, 32 * channels, CV_MAKETYPE(CV_32F, channels));
    float* p = plate.ptr<float>();
    for (size_t i = 0; i < plate.total() * channels; ++i) {
      p[i] = static_cast<float>(SrgbToLinear((i % 256) / 255.0));
    }
    const std::string path = dir.File("codes" + std::to_string(channels) + ".png");
    WritePlate(path, plate);
    const cv::Mat raw = media::ReadImage(path, cv::IMREAD_UNCHANGED);
    EXPECT_EQ(raw.depth(), CV_8U);
    EXPECT_EQ(raw.channels(), channels);
    const cv::Mat back = ReadPlate(path);
    ASSERT_EQ(back.type(), plate.type());
    EXPECT_LE(cv::norm(back, plate, cv::NORM_INF), 1e-6);
  }
}

TEST(ImageIo, Png8And16RoundTripWithinQuantisation) {
  testing::TempDir dir;
  for (const int bits : {8, 16}) {
    for (const int channels : {1, 3}) {
      const cv::Mat plate = RandomPlate(20, 30, channels, 10 + bits + channels);
      PlateWriteOptions options;
      options.bit_depth = bits;
      const std::string path =
          dir.File("p" + std::to_string(bits) + std::to_string(channels) + ".png");
      WritePlate(path, plate, options);
      EXPECT_EQ(media::ReadImage(path, cv::IMREAD_UNCHANGED).depth(), bits == 8 ? CV_8U : CV_16U);
      const cv::Mat back = ReadPlate(path);
      const double step = bits == 8 ? 1.0 / 255 : 1.0 / 65535;
      EXPECT_LE(MaxSrgbDifference(plate, back), 0.5 * step + 1e-6) << bits << " bits";
    }
  }
}

TEST(ImageIo, ChannelsAreRgbInMemoryBgrOnDisk) {
  testing::TempDir dir;
  cv::Mat plate(4, 4, CV_32FC3, cv::Scalar(1.0, 0.0, 0.0));  // pure red
  for (const std::string name : {"red.png", "red.exr", "red.tif"}) {
    WritePlate(dir.File(name), plate);
    const cv::Mat back = ReadPlate(dir.File(name));
    const cv::Vec3f pixel = back.at<cv::Vec3f>(2, 2);
    EXPECT_NEAR(pixel[0], 1.0, 1e-6) << name;
    EXPECT_NEAR(pixel[1], 0.0, 1e-6) << name;
    EXPECT_NEAR(pixel[2], 0.0, 1e-6) << name;
  }
  const cv::Mat raw = media::ReadImage(dir.File("red.png"), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(raw.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 255));  // OpenCV order is BGR
}

TEST(ImageIo, ExrFloatIsExactHalfWithinPrecision) {
  testing::TempDir dir;
  for (const int channels : {1, 3}) {
    // Linear values outside [0, 1] survive in EXR.
    const cv::Mat plate = RandomPlate(17, 23, channels, 40 + channels, -0.5, 4.0);
    PlateWriteOptions options;
    options.exr_pixel_type = ExrPixelType::kFloat;
    WritePlate(dir.File("f.exr"), plate, options);
    const cv::Mat back_float = ReadPlate(dir.File("f.exr"));
    ASSERT_EQ(back_float.type(), plate.type());
    EXPECT_EQ(cv::norm(back_float, plate, cv::NORM_INF), 0.0);

    options.exr_pixel_type = ExrPixelType::kHalf;
    WritePlate(dir.File("h.exr"), plate, options);
    const cv::Mat back_half = ReadPlate(dir.File("h.exr"));
    ASSERT_EQ(back_half.type(), plate.type());
    const float* a = plate.ptr<float>();
    const float* b = back_half.ptr<float>();
    for (size_t i = 0; i < plate.total() * channels; ++i) {
      // Half: 11 significant bits, round to nearest; subnormals below 6e-5 have absolute error.
      EXPECT_NEAR(b[i], a[i], std::abs(a[i]) * std::pow(2.0, -11) + 6e-8) << i;
    }
    // Half files are smaller.
    EXPECT_LT(std::filesystem::file_size(dir.File("h.exr")),
              std::filesystem::file_size(dir.File("f.exr")));
  }
}

std::vector<std::string> ExrChannels(const std::string& path) {
  Imf::InputFile file(path.c_str());
  std::vector<std::string> names;
  for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it) {
    names.push_back(it.name());
  }
  return names;
}

TEST(ImageIo, ExrChannelNames) {
  testing::TempDir dir;
  WritePlate(dir.File("gray.exr"), RandomPlate(5, 6, 1, 1));
  WritePlate(dir.File("rgb.exr"), RandomPlate(5, 6, 3, 2));
  EXPECT_EQ(ExrChannels(dir.File("gray.exr")), std::vector<std::string>({"Y"}));
  EXPECT_EQ(ExrChannels(dir.File("rgb.exr")), std::vector<std::string>({"B", "G", "R"}));
  EXPECT_EQ(ReadPlate(dir.File("gray.exr")).type(), CV_32FC1);
  EXPECT_EQ(ReadPlate(dir.File("rgb.exr")).type(), CV_32FC3);
}

TEST(ImageIo, ExrDataWindowIsPlacedInTheDisplayWindow) {
  // Written directly with OpenEXR: display 6 x 5, data window x 2..4, y 1..3, one channel "L".
  testing::TempDir dir;
  const std::string path = dir.File("window.exr");
  const Imath::Box2i display(Imath::V2i(0, 0), Imath::V2i(5, 4));
  const Imath::Box2i data(Imath::V2i(2, 1), Imath::V2i(4, 3));
  Imf::Header header(display, data);
  header.channels().insert("L", Imf::Channel(Imf::FLOAT));
  std::vector<float> values(9);
  for (int i = 0; i < 9; ++i) values[i] = 0.1f * (i + 1);
  {
    Imf::OutputFile file(path.c_str(), header);
    Imf::FrameBuffer frame_buffer;
    frame_buffer.insert("L", Imf::Slice::Make(Imf::FLOAT, values.data(), data));
    file.setFrameBuffer(frame_buffer);
    file.writePixels(3);
  }
  const cv::Mat plate = ReadPlate(path);
  ASSERT_EQ(plate.type(), CV_32FC1);
  ASSERT_EQ(plate.cols, 6);
  ASSERT_EQ(plate.rows, 5);
  for (int y = 0; y < 5; ++y) {
    for (int x = 0; x < 6; ++x) {
      const bool in_data = x >= 2 && x <= 4 && y >= 1 && y <= 3;
      const float expected = in_data ? values[(y - 1) * 3 + (x - 2)] : 0.0f;
      EXPECT_EQ(plate.at<float>(y, x), expected) << x << "," << y;
    }
  }
}

TEST(ImageIo, JpegAndTiff) {
  testing::TempDir dir;
  cv::Mat ramp(32, 64, CV_32FC1);
  for (int y = 0; y < ramp.rows; ++y) {
    for (int x = 0; x < ramp.cols; ++x)
      ramp.at<float>(y, x) = static_cast<float>(SrgbToLinear(x / 63.0));
  }
  WritePlate(dir.File("ramp.jpg"), ramp);
  EXPECT_LE(MaxSrgbDifference(ramp, ReadPlate(dir.File("ramp.jpg"))), 4.0 / 255);
  PlateWriteOptions options;
  options.bit_depth = 16;
  WritePlate(dir.File("ramp.tiff"), ramp, options);
  EXPECT_EQ(media::ReadImage(dir.File("ramp.tiff"), cv::IMREAD_UNCHANGED).depth(), CV_16U);
  EXPECT_LE(MaxSrgbDifference(ramp, ReadPlate(dir.File("ramp.tiff"))), 0.5 / 65535 + 1e-6);
  // Upper-case extensions are accepted.
  WritePlate(dir.File("RAMP.PNG"), ramp);
  EXPECT_EQ(ReadPlate(dir.File("RAMP.PNG")).type(), CV_32FC1);
}

TEST(ImageIo, ReadsForeignIntegerLayouts) {
  testing::TempDir dir;
  // 16-bit gray written by OpenCV: decoded through the sRGB curve.
  cv::Mat gray16(3, 3, CV_16UC1, cv::Scalar(65535 / 2));
  ASSERT_TRUE(media::WriteImage(dir.File("g16.png"), gray16));
  cv::Mat plate = ReadPlate(dir.File("g16.png"));
  ASSERT_EQ(plate.type(), CV_32FC1);
  EXPECT_NEAR(plate.at<float>(1, 1), SrgbToLinear(32767.0 / 65535), 1e-6);
  // BGRA: alpha dropped, RGB order.
  cv::Mat bgra(3, 3, CV_8UC4, cv::Scalar(255, 0, 0, 128));  // blue
  ASSERT_TRUE(media::WriteImage(dir.File("bgra.png"), bgra));
  plate = ReadPlate(dir.File("bgra.png"));
  ASSERT_EQ(plate.type(), CV_32FC3);
  EXPECT_EQ(plate.at<cv::Vec3f>(0, 0), cv::Vec3f(0, 0, 1));
}

TEST(ImageIo, ClampsOutOfRangeForIntegerFormats) {
  testing::TempDir dir;
  cv::Mat plate(1, 4, CV_32FC1);
  plate.at<float>(0, 0) = -3.0f;
  plate.at<float>(0, 1) = 7.0f;
  plate.at<float>(0, 2) = std::nanf("");
  plate.at<float>(0, 3) = 0.5f;
  WritePlate(dir.File("clamp.png"), plate);
  const cv::Mat back = ReadPlate(dir.File("clamp.png"));
  EXPECT_EQ(back.at<float>(0, 0), 0.0f);
  EXPECT_EQ(back.at<float>(0, 1), 1.0f);
  EXPECT_EQ(back.at<float>(0, 2), 0.0f);
  EXPECT_NEAR(back.at<float>(0, 3), 0.5f, 0.01f);
}

TEST(ImageIo, WritesAtomicallyAndCreatesDirectories) {
  testing::TempDir dir;
  const std::string path = dir.File("a/b/plate.exr");
  WritePlate(path, RandomPlate(4, 4, 1, 3));
  WritePlate(dir.File("a/b/plate.png"), RandomPlate(4, 4, 1, 3));
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.File("a/b"))) {
    ++files;
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
  }
  EXPECT_EQ(files, 2);
}

TEST(ImageIo, BadInputsThrowNamingTheFile) {
  testing::TempDir dir;
  const std::string missing = dir.File("missing.png");
  ExpectThrowsNaming([&] { ReadPlate(missing); }, missing);
  ExpectThrowsNaming([&] { ReadPlate(dir.File("missing.exr")); }, dir.File("missing.exr"));
  const std::string unknown = dir.File("plate.bmp");
  { std::ofstream(unknown) << "x"; }
  ExpectThrowsNaming([&] { ReadPlate(unknown); }, unknown);
  ExpectThrowsNaming([&] { WritePlate(unknown, RandomPlate(2, 2, 1, 1)); }, unknown);
  ExpectThrowsNaming([&] { ReadPlate(dir.File("noextension")); }, dir.File("noextension"));
  for (const std::string name : {"garbage.png", "garbage.exr", "garbage.jpg", "garbage.tif"}) {
    { std::ofstream(dir.File(name)) << "this is not an image"; }
    ExpectThrowsNaming([&] { ReadPlate(dir.File(name)); }, dir.File(name));
  }
  // A truncated EXR.
  WritePlate(dir.File("whole.exr"), RandomPlate(64, 64, 3, 5));
  std::string bytes;
  {
    std::ifstream in(dir.File("whole.exr"), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  {
    std::ofstream(dir.File("truncated.exr"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  ExpectThrowsNaming([&] { ReadPlate(dir.File("truncated.exr")); }, dir.File("truncated.exr"));

  const std::string out = dir.File("out.png");
  ExpectThrowsNaming([&] { WritePlate(out, cv::Mat()); }, out);
  ExpectThrowsNaming([&] { WritePlate(out, cv::Mat(2, 2, CV_8UC1, cv::Scalar(0))); }, out);
  ExpectThrowsNaming([&] { WritePlate(out, cv::Mat(2, 2, CV_32FC4, cv::Scalar(0))); }, out);
  ExpectThrowsNaming([&] { WritePlate(out, cv::Mat(2, 2, CV_64FC1, cv::Scalar(0))); }, out);
  // A directory where the file should go.
  std::filesystem::create_directories(dir.File("occupied.png"));
  ExpectThrowsNaming([&] { WritePlate(dir.File("occupied.png"), RandomPlate(2, 2, 1, 1)); },
                     dir.File("occupied.png"));
  PlateWriteOptions options;
  options.bit_depth = 12;
  EXPECT_THROW(WritePlate(out, RandomPlate(2, 2, 1, 1), options), InputError);
  options.bit_depth = 8;
  options.jpeg_quality = 0;
  EXPECT_THROW(options.Check(), InputError);
}

}  // namespace
}  // namespace sinew
