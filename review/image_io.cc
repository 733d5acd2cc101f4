#include "review/image_io.h"

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStdIO.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <exception>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "core/error.h"
#include "core/file.h"
#include "core/media.h"

namespace sinew {
namespace {

enum class PlateFormat { kPng, kJpeg, kTiff, kExr };

PlateFormat FormatFromPath(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".png") return PlateFormat::kPng;
  if (ext == ".jpg" || ext == ".jpeg") return PlateFormat::kJpeg;
  if (ext == ".tif" || ext == ".tiff") return PlateFormat::kTiff;
  if (ext == ".exr") return PlateFormat::kExr;
  SINEW_THROW_INPUT() << path << ": unknown plate extension \"" << ext
                      << "\" (expected .png, .jpg, .jpeg, .tif, .tiff or .exr)";
}

// Decoding tables: code -> linear.
const std::vector<float>& DecodeTable(int bit_depth) {
  static const std::vector<float> table8 = [] {
    std::vector<float> t(256);
    for (int k = 0; k < 256; ++k) t[k] = static_cast<float>(SrgbToLinear(k / 255.0));
    return t;
  }();
  static const std::vector<float> table16 = [] {
    std::vector<float> t(65536);
    for (int k = 0; k < 65536; ++k) t[k] = static_cast<float>(SrgbToLinear(k / 65535.0));
    return t;
  }();
  return bit_depth == 8 ? table8 : table16;
}

// Encoding thresholds: code(x) = #{k : x >= t_k} with t_k = linear value of sRGB (k + 0.5) / max,
// i.e. round-half-up of LinearToSrgb(x) * max without a pow per sample.
const std::vector<double>& EncodeThresholds(int bit_depth) {
  static const std::vector<double> thresholds8 = [] {
    std::vector<double> t(255);
    for (int k = 0; k < 255; ++k) t[k] = SrgbToLinear((k + 0.5) / 255.0);
    return t;
  }();
  static const std::vector<double> thresholds16 = [] {
    std::vector<double> t(65535);
    for (int k = 0; k < 65535; ++k) t[k] = SrgbToLinear((k + 0.5) / 65535.0);
    return t;
  }();
  return bit_depth == 8 ? thresholds8 : thresholds16;
}

int EncodeSample(float value, const std::vector<double>& thresholds) {
  if (!(value > 0.0f)) return 0;  // also NaN
  return static_cast<int>(
      std::upper_bound(thresholds.begin(), thresholds.end(), static_cast<double>(value)) -
      thresholds.begin());
}

// OpenCV BGR(A)/gray integer or float image -> linear float gray or RGB.
cv::Mat DecodedToLinear(const std::string& path, const cv::Mat& decoded) {
  cv::Mat channels_fixed;
  switch (decoded.channels()) {
    case 1:
      channels_fixed = decoded;
      break;
    case 2:
      cv::extractChannel(decoded, channels_fixed, 0);  // gray + alpha
      break;
    case 3:
      cv::cvtColor(decoded, channels_fixed, cv::COLOR_BGR2RGB);
      break;
    case 4:
      cv::cvtColor(decoded, channels_fixed, cv::COLOR_BGRA2RGB);
      break;
    default:
      SINEW_THROW_INPUT() << path << ": unsupported channel count " << decoded.channels()
                          << " (expected 1 to 4)";
  }
  const int channels = channels_fixed.channels();
  cv::Mat linear(channels_fixed.rows, channels_fixed.cols, CV_MAKETYPE(CV_32F, channels));
  const int depth = channels_fixed.depth();
  if (depth == CV_8U || depth == CV_16U) {
    const std::vector<float>& table = DecodeTable(depth == CV_8U ? 8 : 16);
    const int row_samples = channels_fixed.cols * channels;
    for (int y = 0; y < channels_fixed.rows; ++y) {
      float* out = linear.ptr<float>(y);
      if (depth == CV_8U) {
        const uint8_t* in = channels_fixed.ptr<uint8_t>(y);
        for (int i = 0; i < row_samples; ++i) out[i] = table[in[i]];
      } else {
        const uint16_t* in = channels_fixed.ptr<uint16_t>(y);
        for (int i = 0; i < row_samples; ++i) out[i] = table[in[i]];
      }
    }
  } else if (depth == CV_32F || depth == CV_64F) {
    channels_fixed.convertTo(linear, CV_MAKETYPE(CV_32F, channels));  // float TIFF: linear
  } else {
    SINEW_THROW_INPUT() << path << ": unsupported sample type (expected 8/16-bit or float)";
  }
  return linear;
}

cv::Mat ReadExr(const std::string& path) {
  Imf::InputFile file(path.c_str());
  const Imf::Header& header = file.header();
  const Imath::Box2i data_window = header.dataWindow();
  const Imath::Box2i display_window = header.displayWindow();
  const Imf::ChannelList& channel_list = header.channels();

  std::vector<std::string> names;
  if (channel_list.findChannel("R") && channel_list.findChannel("G") &&
      channel_list.findChannel("B")) {
    names = {"R", "G", "B"};
  } else if (channel_list.findChannel("Y")) {
    names = {"Y"};
  } else {
    std::vector<std::string> all;
    for (auto it = channel_list.begin(); it != channel_list.end(); ++it) all.push_back(it.name());
    if (all.size() != 1) {
      std::string listed;
      for (const std::string& name : all) listed += (listed.empty() ? "" : ", ") + name;
      SINEW_THROW_INPUT() << path << ": EXR channels {" << listed
                          << "}: expected R, G, B, or Y, or a single channel";
    }
    names = all;
  }

  const int width = data_window.max.x - data_window.min.x + 1;
  const int height = data_window.max.y - data_window.min.y + 1;
  const int channels = static_cast<int>(names.size());
  cv::Mat data(height, width, CV_MAKETYPE(CV_32F, channels), cv::Scalar::all(0));
  Imf::FrameBuffer frame_buffer;
  const size_t x_stride = sizeof(float) * channels;
  for (int c = 0; c < channels; ++c) {
    frame_buffer.insert(names[c], Imf::Slice::Make(Imf::FLOAT, data.ptr<float>() + c, data_window,
                                                   x_stride, x_stride * width));
  }
  file.setFrameBuffer(frame_buffer);
  file.readPixels(data_window.min.y, data_window.max.y);
  if (data_window == display_window) return data;

  // Place the data window within the display window (pixels outside it are 0).
  const int out_width = display_window.max.x - display_window.min.x + 1;
  const int out_height = display_window.max.y - display_window.min.y + 1;
  cv::Mat plate(out_height, out_width, data.type(), cv::Scalar::all(0));
  const cv::Rect data_rect(data_window.min.x - display_window.min.x,
                           data_window.min.y - display_window.min.y, width, height);
  const cv::Rect overlap = data_rect & cv::Rect(0, 0, out_width, out_height);
  if (overlap.area() > 0) {
    data(cv::Rect(overlap.x - data_rect.x, overlap.y - data_rect.y, overlap.width, overlap.height))
        .copyTo(plate(overlap));
  }
  return plate;
}

std::string EncodeExr(const cv::Mat& linear, ExrPixelType pixel_type) {
  const int width = linear.cols, height = linear.rows, channels = linear.channels();
  const std::vector<std::string> names =
      channels == 1 ? std::vector<std::string>{"Y"} : std::vector<std::string>{"R", "G", "B"};
  const Imf::PixelType type = pixel_type == ExrPixelType::kHalf ? Imf::HALF : Imf::FLOAT;
  Imf::Header header(width, height);
  header.compression() = Imf::ZIP_COMPRESSION;
  for (const std::string& name : names) header.channels().insert(name, Imf::Channel(type));

  cv::Mat contiguous = linear.isContinuous() ? linear : linear.clone();
  const size_t samples = static_cast<size_t>(width) * height * channels;
  std::vector<Imath::half> halves;
  const char* base = reinterpret_cast<const char*>(contiguous.ptr<float>());
  size_t sample_size = sizeof(float);
  if (type == Imf::HALF) {
    halves.resize(samples);
    const float* in = contiguous.ptr<float>();
    for (size_t i = 0; i < samples; ++i) halves[i] = Imath::half(in[i]);
    base = reinterpret_cast<const char*>(halves.data());
    sample_size = sizeof(Imath::half);
  }
  Imf::FrameBuffer frame_buffer;
  const size_t x_stride = sample_size * channels;
  for (int c = 0; c < channels; ++c) {
    frame_buffer.insert(names[c], Imf::Slice(type, const_cast<char*>(base + c * sample_size),
                                             x_stride, x_stride * width));
  }
  Imf::StdOSStream stream;
  {
    Imf::OutputFile file(stream, header);
    file.setFrameBuffer(frame_buffer);
    file.writePixels(height);
  }
  return stream.str();
}

std::string EncodeInteger(const std::string& path,
                          PlateFormat format,
                          const cv::Mat& linear,
                          const PlateWriteOptions& options) {
  const int bit_depth = format == PlateFormat::kJpeg ? 8 : options.bit_depth;
  const std::vector<double>& thresholds = EncodeThresholds(bit_depth);
  const int channels = linear.channels();
  cv::Mat encoded(linear.rows, linear.cols, CV_MAKETYPE(bit_depth == 8 ? CV_8U : CV_16U, channels));
  for (int y = 0; y < linear.rows; ++y) {
    const float* in = linear.ptr<float>(y);
    for (int x = 0; x < linear.cols; ++x) {
      for (int c = 0; c < channels; ++c) {
        // RGB in memory -> BGR for OpenCV's encoders.
        const int code = EncodeSample(in[x * channels + c], thresholds);
        const int out_c = channels == 3 ? 2 - c : c;
        if (bit_depth == 8) {
          encoded.ptr<uint8_t>(y)[x * channels + out_c] = static_cast<uint8_t>(code);
        } else {
          encoded.ptr<uint16_t>(y)[x * channels + out_c] = static_cast<uint16_t>(code);
        }
      }
    }
  }
  std::vector<int> params;
  const char* ext = ".png";
  if (format == PlateFormat::kJpeg) {
    ext = ".jpg";
    params = {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality};
  } else if (format == PlateFormat::kTiff) {
    ext = ".tiff";
  }
  std::vector<uint8_t> bytes;
  bool ok = false;
  try {
    ok = media::EncodeImage(ext, encoded, &bytes, params);
  } catch (const cv::Exception& e) {
    SINEW_THROW_INPUT() << path << ": cannot encode image: " << e.what();
  }
  if (!ok) SINEW_THROW_INPUT() << path << ": cannot encode image";
  return std::string(bytes.begin(), bytes.end());
}

}  // namespace

double LinearToSrgb(double linear) {
  if (linear < 0.0) return -LinearToSrgb(-linear);
  if (linear <= 0.0031308) return 12.92 * linear;
  return 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
}

double SrgbToLinear(double srgb) {
  if (srgb < 0.0) return -SrgbToLinear(-srgb);
  if (srgb <= 0.04045) return srgb / 12.92;
  return std::pow((srgb + 0.055) / 1.055, 2.4);
}

void PlateWriteOptions::Check() const {
  if (bit_depth != 8 && bit_depth != 16) {
    SINEW_THROW_INPUT() << "PlateWriteOptions.bit_depth: expected 8 or 16, got " << bit_depth;
  }
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    SINEW_THROW_INPUT() << "PlateWriteOptions.jpeg_quality: expected 1..100, got " << jpeg_quality;
  }
}

cv::Mat ReadPlate(const std::string& path) {
  const PlateFormat format = FormatFromPath(path);
  if (!std::filesystem::is_regular_file(path)) {
    SINEW_THROW_INPUT() << path << ": no such plate file";
  }
  if (format == PlateFormat::kExr) {
    try {
      return ReadExr(path);
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {
      SINEW_THROW_INPUT() << path << ": cannot read EXR: " << e.what();
    }
  }
  cv::Mat decoded;
  try {
    decoded = media::ReadImage(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    SINEW_THROW_INPUT() << path << ": cannot decode image: " << e.what();
  }
  if (decoded.empty()) SINEW_THROW_INPUT() << path << ": cannot decode image";
  return DecodedToLinear(path, decoded);
}

void WritePlate(const std::string& path, const cv::Mat& linear, const PlateWriteOptions& options) {
  options.Check();
  const PlateFormat format = FormatFromPath(path);
  if (linear.empty()) SINEW_THROW_INPUT() << path << ": cannot write an empty plate";
  if (linear.type() != CV_32FC1 && linear.type() != CV_32FC3) {
    SINEW_THROW_INPUT() << path << ": plate must be CV_32FC1 or CV_32FC3 (linear float), got "
                        << "type " << linear.type();
  }
  std::string bytes;
  if (format == PlateFormat::kExr) {
    try {
      bytes = EncodeExr(linear, options.exr_pixel_type);
    } catch (const std::exception& e) {
      SINEW_THROW_INPUT() << path << ": cannot encode EXR: " << e.what();
    }
  } else {
    bytes = EncodeInteger(path, format, linear, options);
  }
  WriteFileAtomic(path, bytes);
}

}  // namespace sinew
