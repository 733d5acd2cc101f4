#pragma once
// Plates: camera images as float cv::Mat holding LINEAR values (nominally [0, 1]).
//
// In memory a plate is CV_32FC1 (grayscale) or CV_32FC3 with channels in R, G, B order (not
// OpenCV's BGR; the readers and writers convert). On disk:
// - PNG, JPEG, TIFF (8- or 16-bit integer): sRGB-encoded (IEC 61966-2-1); read through OpenCV and
//   decoded to linear. Float TIFF is taken as linear. Alpha is dropped.
// - EXR (OpenEXR): linear half or float; channel Y for grayscale, R, G, B for colour.
// See docs/review.md.

#include <opencv2/core.hpp>
#include <string>

namespace sinew {

// The exact IEC 61966-2-1 sRGB transfer curve (piecewise: linear toe, 2.4 power), on [0, 1].
// Values outside [0, 1] are extended by odd symmetry around 0 / the same formula above 1.
double LinearToSrgb(double linear);
double SrgbToLinear(double srgb);

enum class ExrPixelType {
  kHalf,   // 16-bit float; relative error <= 2^-11
  kFloat,  // 32-bit float; exact
};

struct PlateWriteOptions {
  // Bits per sample for PNG and TIFF: 8 or 16 (JPEG is always 8).
  int bit_depth = 8;
  // JPEG quality, 1..100.
  int jpeg_quality = 95;
  // Sample type of EXR channels.
  ExrPixelType exr_pixel_type = ExrPixelType::kHalf;

  void Check() const;  // Throws InputError naming the bad field.
};

// Reads a plate (by extension: .png .jpg .jpeg .tif .tiff .exr, any case) as CV_32FC1 or CV_32FC3
// (RGB), linear. Throws InputError naming the file when it is missing, has an unknown extension,
// cannot be decoded or has an unsupported channel layout.
cv::Mat ReadPlate(const std::string& path);

// Writes a CV_32FC1 or CV_32FC3 (RGB) linear plate (by extension, as for ReadPlate), atomically:
// a temporary file beside `path` is renamed into place; parent directories are created.
// Integer formats clamp to [0, 1] (NaN -> 0) and round to the nearest code; EXR keeps values as
// they are. Throws InputError naming the file for an unknown extension, an empty image or one of
// another type, or a failed write.
void WritePlate(const std::string& path,
                const cv::Mat& linear,
                const PlateWriteOptions& options = PlateWriteOptions());

}  // namespace sinew
