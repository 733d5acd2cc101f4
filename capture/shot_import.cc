#include "capture/shot_import.h"

#include <glob.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "capture/c3d.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/media.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "core/progress.h"

namespace sinew {
namespace {

namespace fs = std::filesystem;

inline constexpr const char* kReportFormat = "sinew.shot_import_report";
inline constexpr int kReportVersion = 1;
inline constexpr const char* kReportFile = "shot_import_report.json";

std::string Lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string Join(const std::vector<std::string>& items, const std::string& sep = ", ") {
  std::string out;
  for (size_t i = 0; i < items.size(); ++i) out += (i ? sep : "") + items[i];
  return out;
}

std::string BaseName(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const size_t slash = p.find_last_of('/');
  return slash == std::string::npos ? p : p.substr(slash + 1);
}

std::string ShotName(const std::string& name, const std::string& out_dir) {
  return name.empty() ? BaseName(out_dir) : name;
}

// Millimetres per unit of "mm", "cm", "m"; 0 for anything else.
double MmPerUnit(const std::string& units) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  return 0.0;
}

bool SameRate(double a, double b) {
  return std::abs(a - b) <= 1e-6 * std::max(std::abs(a), std::abs(b));
}

// Natural order: runs of digits compare as numbers (take9 < take10), the rest byte by byte.
bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i])) != 0;
    const bool db = std::isdigit(static_cast<unsigned char>(b[j])) != 0;
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      std::string na = a.substr(i, ie - i), nb = b.substr(j, je - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return a.size() - i < b.size() - j;
  return a < b;
}

// The position of the one integer conversion (%d, %0Nd, %Nd) in a printf pattern, or npos when
// there is none; throws for more than one or for other conversions.
size_t FindIntegerConversion(const std::string& pattern, const std::string& where, size_t* length) {
  size_t found = std::string::npos;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      ++i;
      continue;
    }
    size_t k = i + 1;
    while (k < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[k]))) ++k;
    if (k >= pattern.size() || pattern[k] != 'd') {
      SINEW_THROW_INPUT() << where << ": '" << pattern
                          << "': expected one integer conversion (%d, %04d) and no other '%' "
                             "(write %% for a percent sign)";
    }
    if (found != std::string::npos) {
      SINEW_THROW_INPUT() << where << ": '" << pattern << "' has more than one %d conversion";
    }
    found = i;
    *length = k + 1 - i;
    i = k;
  }
  return found;
}

bool HasGlobCharacters(const std::string& s) { return s.find_first_of("*?[") != std::string::npos; }

std::string FormatFrame(const std::string& pattern, int frame) {
  char buf[4096];
  std::snprintf(buf, sizeof(buf), pattern.c_str(), frame);
  return buf;
}

// One camera's frames, read in increasing camera-frame order.
class FrameSource {
 public:
  FrameSource(const FootageSource& source, const std::string& where)
      : source_(source), where_(where) {
    size_t length = 0;
    const size_t conv = FindIntegerConversion(source.path, where, &length);
    if (conv != std::string::npos) {
      kind_ = FootageKind::kPattern;
      ScanPattern(conv);
    } else if (HasGlobCharacters(source.path)) {
      kind_ = FootageKind::kGlob;
      ScanGlob();
    } else {
      kind_ = FootageKind::kVideo;
      OpenVideo();
    }
  }

  FootageKind kind() const { return kind_; }
  double fps() const { return fps_; }
  // Camera frame numbers available: [first(), first() + count()).
  int first() const { return numbers_.empty() ? video_first_ : numbers_.front(); }
  int count() const {
    if (kind_ == FootageKind::kVideo) return video_count_;
    return numbers_.empty() ? 0 : numbers_.back() - numbers_.front() + 1;
  }
  // Throws naming the first missing file of [first, first + count) (patterns may have holes).
  void CheckRange(int first, int count) const {
    if (kind_ != FootageKind::kPattern) return;
    for (int n = first; n < first + count; ++n) {
      if (!std::binary_search(numbers_.begin(), numbers_.end(), n)) {
        SINEW_THROW_INPUT() << where_ << ": " << FormatFrame(source_.path, n)
                            << " does not exist (camera frame " << n << ", shot frame "
                            << n - source_.offset << ")";
      }
    }
  }
  // The frame's image as decoded; `name` receives what to call it in messages. Calls must ask
  // for increasing frames.
  cv::Mat Read(int frame, std::string* name) {
    if (kind_ == FootageKind::kVideo) {
      *name = source_.path + " frame " + std::to_string(frame);
      SINEW_CHECK(frame >= next_video_frame_) << "video frames must be read in order";
      while (next_video_frame_ < frame) {
        if (!video_.Grab()) VideoEnded(next_video_frame_);
        ++next_video_frame_;
      }
      cv::Mat image;
      if (!video_.Read(&image) || image.empty()) VideoEnded(frame);
      ++next_video_frame_;
      return image;
    }
    const std::string path =
        kind_ == FootageKind::kPattern ? FormatFrame(source_.path, frame) : files_[frame];
    *name = path;
    cv::Mat image = media::ReadImage(path, cv::IMREAD_UNCHANGED);
    if (image.empty()) SINEW_THROW_INPUT() << where_ << ": " << path << ": cannot read the image";
    return image;
  }

 private:
  void ScanPattern(size_t conv) {
    const std::string dir = DirName(source_.path);
    const std::string base = BaseName(source_.path);
    if (conv < source_.path.size() - base.size()) {
      SINEW_THROW_INPUT() << where_ << ": '" << source_.path
                          << "': the frame number (%d) must be in the file name, not the folder";
    }
    if (!IsDirectory(dir)) SINEW_THROW_INPUT() << where_ << ": " << dir << ": no such folder";
    // The file names' text before the number ("%%" in the pattern is one '%').
    size_t base_length = 0;
    const size_t pct = FindIntegerConversion(base, where_, &base_length);
    std::string prefix;
    for (size_t i = 0; i < pct; ++i) {
      prefix.push_back(base[i]);
      if (base[i] == '%') ++i;
    }
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
      size_t k = prefix.size();
      while (k < name.size() && name[k] == ' ') ++k;
      size_t e = k;
      while (e < name.size() && std::isdigit(static_cast<unsigned char>(name[e]))) ++e;
      if (e == k || e - k > 9) continue;
      const int n = std::stoi(name.substr(k, e - k));
      if (FormatFrame(base, n) == name) numbers_.push_back(n);
    }
    std::sort(numbers_.begin(), numbers_.end());
    if (numbers_.empty()) {
      SINEW_THROW_INPUT() << where_ << ": no file matches '" << source_.path << "' (e.g. "
                          << FormatFrame(source_.path, 1) << ")";
    }
  }

  void ScanGlob() {
    glob_t g;
    const int rc = ::glob(source_.path.c_str(), 0, nullptr, &g);
    if (rc == 0) {
      for (size_t i = 0; i < g.gl_pathc; ++i) {
        if (!IsDirectory(g.gl_pathv[i])) files_.push_back(g.gl_pathv[i]);
      }
    }
    ::globfree(&g);
    if (files_.empty())
      SINEW_THROW_INPUT() << where_ << ": no file matches '" << source_.path << "'";
    std::sort(files_.begin(), files_.end(), NaturalLess);
    for (int i = 0; i < int(files_.size()); ++i) numbers_.push_back(i);
  }

  void OpenVideo() {
    if (!FileExists(source_.path))
      SINEW_THROW_INPUT() << where_ << ": " << source_.path << ": no such file";
    if (IsDirectory(source_.path)) {
      SINEW_THROW_INPUT() << where_ << ": " << source_.path
                          << " is a folder; expected a video, a printf pattern (frames/%06d.png) "
                             "or a glob (frames/*.png)";
    }
    if (!video_.Open(source_.path)) {
      SINEW_THROW_INPUT() << where_ << ": " << source_.path
                          << ": cannot open as a video (expected a video file OpenCV can decode, "
                             "a printf pattern or a glob)";
    }
    fps_ = video_.Get(cv::CAP_PROP_FPS);
    if (!std::isfinite(fps_) || fps_ <= 0 || fps_ > 10000) fps_ = 0;
    const double n = video_.Get(cv::CAP_PROP_FRAME_COUNT);
    if (std::isfinite(n) && n > 0 && n < 1e8) {
      video_count_ = int(std::lround(n));
    } else {
      // The container does not say: count by decoding, then start again.
      video_count_ = 0;
      while (video_.Grab()) ++video_count_;
      video_.Release();
      video_.Open(source_.path);
    }
    if (video_count_ <= 0)
      SINEW_THROW_INPUT() << where_ << ": " << source_.path << ": the video has no frames";
  }

  [[noreturn]] void VideoEnded(int frame) const {
    SINEW_THROW_INPUT() << where_ << ": " << source_.path << ": cannot decode frame " << frame
                        << " (the video claims " << video_count_
                        << " frames; give --first-frame and --frames to import fewer)";
  }

  FootageSource source_;
  std::string where_;
  FootageKind kind_ = FootageKind::kVideo;
  std::vector<int> numbers_;        // pattern: file numbers; glob: positions
  std::vector<std::string> files_;  // glob: paths in natural order
  media::VideoReader video_;
  int video_first_ = 0, video_count_ = 0, next_video_frame_ = 0;
  double fps_ = 0.0;
};

// A decoded frame as the plate to write: 8- or 16-bit, alpha dropped, one channel when the
// colour channels are all equal. Throws naming `name` for other sample types.
cv::Mat ToPlate(const cv::Mat& image, const std::string& name) {
  if (image.depth() != CV_8U && image.depth() != CV_16U) {
    SINEW_THROW_INPUT() << name
                        << ": unsupported sample type (expected 8- or 16-bit integer images)";
  }
  const int c = image.channels();
  if (c == 1) return image;
  std::vector<cv::Mat> ch;
  cv::split(image, ch);
  if (c == 2) return ch[0];  // grey + alpha
  if (c != 3 && c != 4) SINEW_THROW_INPUT() << name << ": unsupported channel count " << c;
  const bool grey = cv::countNonZero(ch[0] != ch[1]) == 0 && cv::countNonZero(ch[0] != ch[2]) == 0;
  if (grey) return ch[0];
  if (c == 3) return image;
  cv::Mat bgr;
  cv::merge(std::vector<cv::Mat>{ch[0], ch[1], ch[2]}, bgr);
  return bgr;
}

void CheckPlateSize(const cv::Mat& image, const Camera& cam, const std::string& name) {
  if (image.cols != cam.width || image.rows != cam.height) {
    SINEW_THROW_INPUT() << name << ": the image is " << image.cols << "x" << image.rows
                        << ", the calibration's camera '" << cam.name << "' is " << cam.width << "x"
                        << cam.height;
  }
}

Json ListJson(const std::vector<std::string>& v) {
  Json j = Json::array();
  for (const std::string& s : v) j.push_back(s);
  return j;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Calibration.

std::string ToString(CalibrationFormat format) {
  switch (format) {
    case CalibrationFormat::kAuto:
      return "auto";
    case CalibrationFormat::kSinew:
      return "sinew";
    case CalibrationFormat::kColmap:
      return "colmap";
    case CalibrationFormat::kOpenCv:
      return "opencv";
  }
  return "?";
}

CalibrationFormat CalibrationFormatFromString(const std::string& name, const std::string& field) {
  for (CalibrationFormat f : {CalibrationFormat::kAuto, CalibrationFormat::kSinew,
                              CalibrationFormat::kColmap, CalibrationFormat::kOpenCv}) {
    if (ToString(f) == name) return f;
  }
  SINEW_THROW_INPUT() << field << ": expected auto, sinew, colmap or opencv, got '" << name << "'";
}

namespace {

bool IsYaml(const std::string& path) {
  const std::string p = Lower(path);
  return EndsWith(p, ".yml") || EndsWith(p, ".yaml");
}

std::vector<std::string> YamlFilesIn(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && IsYaml(entry.path().string()))
      files.push_back(entry.path().string());
  }
  std::sort(files.begin(), files.end(), NaturalLess);
  return files;
}

bool IsColmapModel(const std::string& dir) {
  return FileExists(JoinPath(dir, "cameras.txt")) || FileExists(JoinPath(dir, "cameras.bin"));
}

}  // namespace

Calibration ReadAnyCalibration(const CalibrationImportOptions& options,
                               CalibrationFormat* format_used) {
  const std::string& path = options.path;
  if (path.empty()) SINEW_THROW_INPUT() << "--calibration: expected a calibration file or folder";
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": no such file or folder (--calibration)";
  CalibrationFormat format = options.format;
  if (format == CalibrationFormat::kAuto) {
    if (IsDirectory(path)) {
      if (IsColmapModel(path)) {
        format = CalibrationFormat::kColmap;
      } else if (!YamlFilesIn(path).empty()) {
        format = CalibrationFormat::kOpenCv;
      } else {
        SINEW_THROW_INPUT() << path
                            << ": neither a COLMAP model (cameras.txt or cameras.bin) nor a folder "
                               "of OpenCV YAML files (*.yml, *.yaml); give --calibration-format";
      }
    } else if (IsYaml(path)) {
      format = CalibrationFormat::kOpenCv;
    } else if (EndsWith(Lower(path), ".json")) {
      format = CalibrationFormat::kSinew;
    } else {
      SINEW_THROW_INPUT() << path
                          << ": cannot tell the calibration format from the name (expected .json, "
                             ".yml/.yaml or a folder); give --calibration-format";
    }
  }
  Calibration calibration;
  switch (format) {
    case CalibrationFormat::kSinew:
      if (IsDirectory(path))
        SINEW_THROW_INPUT() << path << ": expected a calibration.json file, got a folder";
      calibration = ReadCalibration(path);
      break;
    case CalibrationFormat::kColmap:
      if (!IsDirectory(path) || !IsColmapModel(path)) {
        SINEW_THROW_INPUT() << path
                            << ": expected a COLMAP model folder (cameras.txt or cameras.bin)";
      }
      options.colmap.Check();
      calibration = ReadColmapModel(path, options.colmap).calibration;
      break;
    case CalibrationFormat::kOpenCv: {
      const std::vector<std::string> files =
          IsDirectory(path) ? YamlFilesIn(path) : std::vector<std::string>{path};
      if (files.empty())
        SINEW_THROW_INPUT() << path << ": no OpenCV YAML files (*.yml, *.yaml) in the folder";
      for (const std::string& f : files) calibration.cameras.push_back(ReadOpenCvYaml(f, ""));
      break;
    }
    case CalibrationFormat::kAuto:
      break;
  }
  if (calibration.cameras.empty())
    SINEW_THROW_INPUT() << path << ": the calibration has no cameras";
  try {
    calibration.Check();
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << path << ": " << e.what();
  }
  if (format_used) *format_used = format;
  return calibration;
}

// ---------------------------------------------------------------------------------------------
// Footage.

std::string ToString(FootageKind kind) {
  switch (kind) {
    case FootageKind::kVideo:
      return "video";
    case FootageKind::kPattern:
      return "pattern";
    case FootageKind::kGlob:
      return "glob";
  }
  return "?";
}

FootageSource ParseFootageSource(const std::string& text, const std::string& field) {
  const std::string expected = "expected NAME=PATH_OR_PATTERN[@OFFSET] (e.g. cam_left=left.mov@3)";
  const size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 >= text.size()) {
    SINEW_THROW_INPUT() << field << " '" << text << "': " << expected;
  }
  FootageSource s;
  s.camera = text.substr(0, eq);
  s.path = text.substr(eq + 1);
  const size_t at = s.path.find_last_of('@');
  if (at != std::string::npos) {
    const std::string tail = s.path.substr(at + 1);
    size_t k = (!tail.empty() && (tail[0] == '-' || tail[0] == '+')) ? 1 : 0;
    bool digits = k < tail.size();
    for (size_t i = k; i < tail.size(); ++i)
      digits &= std::isdigit(static_cast<unsigned char>(tail[i])) != 0;
    if (digits && tail.size() - k <= 9) {
      s.offset = std::stoi(tail);
      s.path = s.path.substr(0, at);
    }
  }
  if (s.path.empty()) SINEW_THROW_INPUT() << field << " '" << text << "': " << expected;
  return s;
}

void FootageImportOptions::Check() const {
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: expected the shot folder to write";
  if (cameras.empty())
    SINEW_THROW_INPUT() << "--camera: expected at least one NAME=PATH_OR_PATTERN[@OFFSET]";
  std::set<std::string> seen;
  for (const FootageSource& c : cameras) {
    if (!seen.insert(c.camera).second)
      SINEW_THROW_INPUT() << "--camera: camera '" << c.camera << "' is given twice";
  }
  if (!(fps >= 0) || !std::isfinite(fps))
    SINEW_THROW_INPUT() << "--fps: expected a positive rate, got " << fps;
  if (first_frame && *first_frame < 0) {
    SINEW_THROW_INPUT() << "--first-frame: expected a frame number >= 0, got " << *first_frame;
  }
  if (frame_count < 0)
    SINEW_THROW_INPUT() << "--frames: expected a frame count >= 1, got " << frame_count;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

FootageImportSummary ImportFootage(const FootageImportOptions& options) {
  options.Check();
  FootageImportSummary summary;
  summary.out_dir = options.out_dir;
  const Calibration full = ReadAnyCalibration(options.calibration, &summary.calibration_format);
  // Camera names: every source must name a calibration camera.
  std::vector<std::string> given, unknown;
  for (const FootageSource& c : options.cameras) {
    given.push_back(c.camera);
    if (full.Find(c.camera) < 0) unknown.push_back(c.camera);
  }
  if (!unknown.empty()) {
    SINEW_THROW_INPUT() << options.calibration.path << ": no camera called " << Join(unknown)
                        << " in the calibration (--camera names: " << Join(given)
                        << "; the calibration's cameras: " << Join(full.Names()) << ")";
  }
  Calibration calibration;  // the imported cameras, in the calibration's order
  for (const Camera& cam : full.cameras) {
    if (std::find(given.begin(), given.end(), cam.name) != given.end()) {
      calibration.cameras.push_back(cam);
    } else {
      summary.unused_calibration_cameras.push_back(cam.name);
    }
  }

  // Frame ranges and rates.
  const int C = int(options.cameras.size());
  std::vector<std::unique_ptr<FrameSource>> sources;
  for (const FootageSource& c : options.cameras) {
    sources.push_back(std::make_unique<FrameSource>(c, "--camera " + c.camera));
  }
  double video_fps = 0;
  std::string video_fps_from;
  for (int i = 0; i < C; ++i) {
    const FrameSource& s = *sources[i];
    if (s.kind() != FootageKind::kVideo || s.fps() <= 0) continue;
    if (video_fps == 0) {
      video_fps = s.fps();
      video_fps_from = options.cameras[i].path;
    } else if (!SameRate(video_fps, s.fps()) && !(options.fps > 0 && options.force_fps)) {
      SINEW_THROW_INPUT() << options.cameras[i].path << ": the video runs at " << s.fps()
                          << " fps, " << video_fps_from << " at " << video_fps
                          << " fps (declare the shot's rate with --fps and --force-fps)";
    }
  }
  if (options.fps > 0) {
    if (video_fps > 0 && !SameRate(video_fps, options.fps) && !options.force_fps) {
      SINEW_THROW_INPUT() << "--fps " << options.fps << " contradicts " << video_fps_from << " ("
                          << video_fps << " fps; pass --force-fps to use " << options.fps << ")";
    }
    summary.fps = options.fps;
    summary.fps_source = video_fps > 0 && !SameRate(video_fps, options.fps)
                             ? "declared (forced over the video's)"
                             : "declared";
  } else if (video_fps > 0) {
    summary.fps = video_fps;
    summary.fps_source = "video";
  } else {
    SINEW_THROW_INPUT()
        << "--fps: image sequences carry no frame rate and no video says one; give --fps";
  }
  // Shot frames every camera has: camera frame n is shot frame n - offset.
  int lo = std::numeric_limits<int>::min(), hi = std::numeric_limits<int>::max();
  for (int i = 0; i < C; ++i) {
    const int off = options.cameras[i].offset;
    lo = std::max(lo, sources[i]->first() - off);
    hi = std::min(hi, sources[i]->first() + sources[i]->count() - 1 - off);
  }
  auto ranges = [&] {
    std::ostringstream s;
    for (int i = 0; i < C; ++i) {
      const int off = options.cameras[i].offset;
      s << (i ? "; " : "") << options.cameras[i].camera << " camera frames " << sources[i]->first()
        << ".." << sources[i]->first() + sources[i]->count() - 1 << " (offset " << off
        << ": shot frames " << sources[i]->first() - off << ".."
        << sources[i]->first() + sources[i]->count() - 1 - off << ")";
    }
    return s.str();
  };
  const int first = options.first_frame ? *options.first_frame : lo;
  if (!options.first_frame && lo < 0) {
    SINEW_THROW_INPUT() << "the cameras' common frames start at shot frame " << lo
                        << "; shot frames are >= 0: give --first-frame (" << ranges() << ")";
  }
  const int count = options.frame_count > 0 ? options.frame_count : hi - first + 1;
  if (lo > hi || first < lo || count <= 0 || int64_t(first) + count - 1 > hi) {
    SINEW_THROW_INPUT() << "shot frames " << first << ".."
                        << int64_t(first) + std::max(count, 1) - 1
                        << " are not all in every camera's footage (" << ranges() << ")";
  }
  for (int i = 0; i < C; ++i) sources[i]->CheckRange(first + options.cameras[i].offset, count);
  summary.first_frame = first;
  summary.frame_count = count;

  // First frames: size against the calibration, before anything is written.
  std::vector<cv::Mat> first_plates(C);
  for (int i = 0; i < C; ++i) {
    std::string name;
    first_plates[i] = ToPlate(sources[i]->Read(first + options.cameras[i].offset, &name), name);
    CheckPlateSize(first_plates[i], calibration.Get(options.cameras[i].camera), name);
  }

  StagedDirectory out(options.out_dir);
  ShotInfo shot;
  shot.dir = out.path();
  shot.name = ShotName(options.name, options.out_dir);
  shot.fps = summary.fps;
  shot.first_frame = first;
  shot.frame_count = count;
  WriteCalibration(JoinPath(out.path(), "calibration.json"), calibration);
  summary.cameras.resize(C);
  Progress progress("shot import", long(C) * count, "frames");
  ParallelFor(0, C, options.threads, [&](int i) {
    const FootageSource& src = options.cameras[i];
    const Camera& cam = calibration.Get(src.camera);
    const std::string dir = JoinPath(out.path(), "plates/" + src.camera);
    MakeDirectories(dir);
    FootageCameraSummary& s = summary.cameras[i];
    s.camera = src.camera;
    s.path = src.path;
    s.kind = sources[i]->kind();
    s.offset = src.offset;
    s.first_available = sources[i]->first();
    s.available = sources[i]->count();
    s.fps = sources[i]->fps();
    s.width = cam.width;
    s.height = cam.height;
    s.bit_depth = first_plates[i].depth() == CV_16U ? 16 : 8;
    int max_channels = 1;
    for (int k = 0; k < count; ++k) {
      cv::Mat plate;
      std::string name;
      if (k == 0) {
        plate = first_plates[i];
        first_plates[i].release();
      } else {
        plate = ToPlate(sources[i]->Read(first + k + src.offset, &name), name);
        CheckPlateSize(plate, cam, name);
      }
      max_channels = std::max(max_channels, plate.channels());
      if ((plate.depth() == CV_16U ? 16 : 8) != s.bit_depth) {
        SINEW_THROW_INPUT() << name << ": " << (plate.depth() == CV_16U ? 16 : 8)
                            << "-bit, the camera's first frame is " << s.bit_depth << "-bit";
      }
      char file[32];
      std::snprintf(file, sizeof(file), "%06d.png", first + k);
      const std::string path = JoinPath(dir, file);
      if (!media::WriteImage(path, plate)) SINEW_THROW_INPUT() << path << ": cannot write the plate";
      progress.Advance();
    }
    s.channels = max_channels;
  });
  progress.Finish();
  for (const FootageSource& c : options.cameras)
    shot.plates[c.camera] = "plates/" + c.camera + "/%06d.png";
  WriteShot(out.path(), shot);
  summary.frames_written = long(C) * count;

  Json report = MakeJsonDocument(kReportFormat, kReportVersion);
  report["kind"] = "footage";
  report["calibration"] = {{"path", options.calibration.path},
                           {"format", ToString(summary.calibration_format)},
                           {"cameras", ListJson(calibration.Names())},
                           {"unused_cameras", ListJson(summary.unused_calibration_cameras)}};
  report["fps"] = {{"value", summary.fps}, {"source", summary.fps_source}};
  report["first_frame"] = first;
  report["frame_count"] = count;
  Json cams = Json::array();
  for (const FootageCameraSummary& s : summary.cameras) {
    cams.push_back(
        {{"camera", s.camera},
         {"source", s.path},
         {"kind", ToString(s.kind)},
         {"offset", s.offset},
         {"camera_frames_available", {s.first_available, s.first_available + s.available - 1}},
         {"camera_frames_used", {first + s.offset, first + count - 1 + s.offset}},
         {"video_fps", s.fps},
         {"width", s.width},
         {"height", s.height},
         {"channels", s.channels},
         {"bit_depth", s.bit_depth}});
  }
  report["cameras"] = cams;
  WriteJson(JoinPath(out.path(), kReportFile), report);
  out.Commit();
  return summary;
}

// ---------------------------------------------------------------------------------------------
// Name maps and axes.

MarkerNameMap ReadMarkerNameMap(const std::string& path) {
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": no such file (the marker name map)";
  const Json j = ReadJsonFormat(path, kMarkerNameMapFormat, kMarkerNameMapVersion);
  // JSON parsers keep the last of repeated keys; a repeated studio label is a mistake to name.
  {
    std::vector<std::set<std::string>> keys;
    std::string repeated;
    Json::parser_callback_t cb = [&](int, Json::parse_event_t event, Json& parsed) {
      if (event == Json::parse_event_t::object_start) {
        keys.emplace_back();
      } else if (event == Json::parse_event_t::object_end) {
        if (!keys.empty()) keys.pop_back();
      } else if (event == Json::parse_event_t::key && !keys.empty() && parsed.is_string()) {
        if (!keys.back().insert(parsed.get<std::string>()).second && repeated.empty()) {
          repeated = parsed.get<std::string>();
        }
      }
      return true;
    };
    const Json parsed = Json::parse(ReadFileToString(path), cb, /*allow_exceptions=*/false);
    (void)parsed;
    if (!repeated.empty())
      SINEW_THROW_INPUT() << path << ": key '" << repeated << "' appears twice";
  }
  const JsonReader r(j, path);
  MarkerNameMap m;
  const JsonReader map = r.At("map");
  if (!map.json().is_object())
    map.Fail(map.where(), "an object {\"STUDIO_LABEL\": \"sinew_marker\", ...}");
  std::map<std::string, std::string> target_of;
  for (auto it = map.json().begin(); it != map.json().end(); ++it) {
    const std::string where = map.where() + "." + it.key();
    if (it.key().empty()) map.Fail(map.where(), "non-empty studio labels");
    if (!it.value().is_string() || it.value().get<std::string>().empty()) {
      map.Fail(where, "a sinew marker name (a non-empty string)");
    }
    const std::string target = it.value().get<std::string>();
    auto [pos, inserted] = target_of.emplace(target, it.key());
    if (!inserted) {
      SINEW_THROW_INPUT() << where << ": labels '" << pos->second << "' and '" << it.key()
                          << "' both map onto marker '" << target << "' (one label per marker)";
    }
    m.map[it.key()] = target;
  }
  if (m.map.empty()) map.Fail(map.where(), "at least one label -> marker entry");
  if (r.Has("ignore")) {
    const std::vector<std::string> ignore = r.Strings("ignore");
    for (size_t i = 0; i < ignore.size(); ++i) {
      const std::string where = path + ".ignore[" + std::to_string(i) + "]";
      if (ignore[i].empty()) r.Fail(where, "a non-empty studio label");
      if (m.map.count(ignore[i])) {
        SINEW_THROW_INPUT() << where << ": label '" << ignore[i] << "' is both mapped (onto '"
                            << m.map[ignore[i]] << "') and ignored";
      }
      if (!m.ignore.insert(ignore[i]).second)
        SINEW_THROW_INPUT() << where << ": label '" << ignore[i] << "' is listed twice";
    }
  }
  return m;
}

void WriteMarkerNameMap(const std::string& path, const MarkerNameMap& map) {
  Json j = MakeJsonDocument(kMarkerNameMapFormat, kMarkerNameMapVersion);
  j["map"] = Json::object();
  for (const auto& [label, marker] : map.map) j["map"][label] = marker;
  if (!map.ignore.empty()) {
    j["ignore"] = Json::array();
    for (const std::string& label : map.ignore) j["ignore"].push_back(label);
  }
  WriteJson(path, j);
}

Eigen::Matrix3d ParseAxes(const std::string& text, const std::string& field) {
  const std::string expected =
      "expected three of x, y, z, each once and optionally signed, for sinew's X,Y,Z (e.g. x,z,-y)";
  std::vector<std::string> items;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    items.push_back(Lower(item));
  }
  if (items.size() != 3) SINEW_THROW_INPUT() << field << " '" << text << "': " << expected;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  bool used[3] = {false, false, false};
  for (int row = 0; row < 3; ++row) {
    std::string s = items[row];
    double sign = 1;
    if (!s.empty() && (s[0] == '-' || s[0] == '+')) {
      sign = s[0] == '-' ? -1 : 1;
      s = s.substr(1);
    }
    if (s.size() != 1 || s[0] < 'x' || s[0] > 'z' || used[s[0] - 'x']) {
      SINEW_THROW_INPUT() << field << " '" << text << "': " << expected;
    }
    used[s[0] - 'x'] = true;
    A(row, s[0] - 'x') = sign;
  }
  return A;
}

std::string ToString(MarkerSpace space) { return space == MarkerSpace::kRig ? "rig" : "head"; }

MarkerSpace MarkerSpaceFromString(const std::string& name, const std::string& field) {
  if (name == "rig") return MarkerSpace::kRig;
  if (name == "head") return MarkerSpace::kHead;
  SINEW_THROW_INPUT() << field << ": expected rig or head, got '" << name << "'";
}

// ---------------------------------------------------------------------------------------------
// Labelled markers.

void MarkerImportOptions::Check() const {
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: expected the shot folder to write";
  if (tracks_path.empty()) SINEW_THROW_INPUT() << "--tracks: expected a .c3d or .trc file";
  if (name_map_path.empty())
    SINEW_THROW_INPUT() << "--name-map: expected a sinew.marker_name_map file";
  if (layout_path.empty()) SINEW_THROW_INPUT() << "--markers: expected the actor's markers.json";
  if (!units.empty() && MmPerUnit(units) == 0)
    SINEW_THROW_INPUT() << "--units: expected mm, cm or m, got '" << units << "'";
  if (force_units && units.empty()) SINEW_THROW_INPUT() << "--force-units: needs --units";
  if (force_fps && !(fps > 0)) SINEW_THROW_INPUT() << "--force-fps: needs --fps";
  ParseAxes(axes);
  if (!(fps >= 0) || !std::isfinite(fps))
    SINEW_THROW_INPUT() << "--fps: expected a positive rate, got " << fps;
  if (frame_count < 0)
    SINEW_THROW_INPUT() << "--frames: expected a frame count >= 1, got " << frame_count;
  if (smoothing_frames < 0)
    SINEW_THROW_INPUT() << "--smoothing-frames: expected >= 0, got " << smoothing_frames;
  if (!(max_stable_rms_mm > 0))
    SINEW_THROW_INPUT() << "--max-stable-rms-mm: expected > 0, got " << max_stable_rms_mm;
  if (!(max_scale_ratio > 1))
    SINEW_THROW_INPUT() << "max_scale_ratio: expected > 1, got " << max_scale_ratio;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

namespace {

// The layout and, when the actor package around it has one, its neutral mesh.
struct LayoutAndNeutral {
  std::string path;
  MarkerLayout layout;
  bool has_neutral = false;
  Eigen::MatrixX3d neutral_markers;  // #layout x 3, head space
};

LayoutAndNeutral ReadLayoutAndNeutral(const std::string& given) {
  LayoutAndNeutral out;
  out.path = given;
  if (IsDirectory(given)) {
    if (FileExists(JoinPath(given, "markers.json"))) {
      out.path = JoinPath(given, "markers.json");
    } else if (FileExists(JoinPath(given, "actor/markers.json"))) {
      out.path = JoinPath(given, "actor/markers.json");
    } else {
      SINEW_THROW_INPUT()
          << given
          << ": no markers.json in the folder (--markers: an actor's markers.json or its package)";
    }
  }
  if (!FileExists(out.path)) SINEW_THROW_INPUT() << out.path << ": no such file (--markers)";
  const std::string actor_json = JoinPath(DirName(out.path), "actor.json");
  if (FileExists(actor_json)) {
    const Json j = ReadJsonFormat(actor_json, "sinew.actor", 1);
    const JsonReader r(j, actor_json);
    const std::string neutral =
        r.Has("files") ? r.At("files").String("neutral", "neutral.obj") : "neutral.obj";
    const TriMesh mesh = ReadMesh(JoinPath(DirName(out.path), neutral));
    out.layout = ReadMarkerLayout(out.path, int(mesh.faces.rows()));
    out.neutral_markers = out.layout.Evaluate(mesh.vertices, mesh.faces);
    out.has_neutral = true;
  } else {
    out.layout = ReadMarkerLayout(out.path);
  }
  if (out.layout.size() == 0) SINEW_THROW_INPUT() << out.path << ": the layout has no markers";
  return out;
}

// A checked number, or null when it was not checked.
Json OptionalJson(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

std::optional<double> Median(std::vector<double> v) {
  if (v.empty()) return std::nullopt;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Median over frames of the RMS distance of the valid markers from their centroid, divided by
// the same on the neutral; none when no frame has 3 valid markers.
std::optional<double> ScaleRatio(const Tracks3d& t, const Eigen::MatrixX3d& neutral) {
  std::vector<double> ratios;
  for (int f = 0; f < t.num_frames(); ++f) {
    std::vector<int> valid;
    for (int m = 0; m < t.num_markers(); ++m) {
      if (t.Valid(f, m)) valid.push_back(m);
    }
    if (valid.size() < 3) continue;
    Eigen::MatrixX3d a(valid.size(), 3), b(valid.size(), 3);
    for (size_t i = 0; i < valid.size(); ++i) {
      a.row(i) = t.Position(f, valid[i]).transpose();
      b.row(i) = neutral.row(valid[i]);
    }
    const double sa = std::sqrt((a.rowwise() - a.colwise().mean()).rowwise().squaredNorm().mean());
    const double sb = std::sqrt((b.rowwise() - b.colwise().mean()).rowwise().squaredNorm().mean());
    if (sb > 0) ratios.push_back(sa / sb);
  }
  return Median(ratios);
}

}  // namespace

MarkerImportSummary ImportMarkers(const MarkerImportOptions& options) {
  options.Check();
  MarkerImportSummary summary;
  summary.out_dir = options.out_dir;
  const std::string& path = options.tracks_path;
  if (!FileExists(path) || IsDirectory(path))
    SINEW_THROW_INPUT() << path << ": no such file (--tracks)";
  const std::string ext = Lower(path.substr(std::min(path.size(), path.find_last_of('.'))));
  if (ext != ".c3d" && ext != ".trc") {
    SINEW_THROW_INPUT() << path << ": expected a labelled marker file .c3d or .trc, got '" << ext
                        << "'";
  }
  const MarkerNameMap name_map = ReadMarkerNameMap(options.name_map_path);
  const LayoutAndNeutral layout = ReadLayoutAndNeutral(options.layout_path);
  summary.neutral_found = layout.has_neutral;
  summary.layout_markers = layout.layout.size();
  for (const auto& [label, marker] : name_map.map) {
    if (layout.layout.Find(marker) < 0) {
      std::vector<std::string> some = layout.layout.Names();
      some.resize(std::min<size_t>(some.size(), 5));
      SINEW_THROW_INPUT() << options.name_map_path << ".map." << label << ": '" << marker
                          << "' is not a marker of the layout " << layout.path << " ("
                          << layout.layout.size() << " markers, e.g. " << Join(some) << ")";
    }
  }

  // The file, in mm as its reader converts.
  Tracks3d file;
  std::string where_units;
  if (ext == ".c3d") {
    C3dInfo info;
    file = ParseC3d(ReadFileToString(path), path, C3dReadOptions(), &info);
    if (info.units_declared) summary.file_units = Lower(info.units);
    where_units = "POINT:UNITS";
  } else {
    file = ReadTrc(path, &summary.file_units);
    where_units = "the TRC header's Units";
  }
  summary.file_markers = file.num_markers();
  // Units: the file's, or declared; a contradiction needs --force-units, and then the declared
  // unit rescales the file's numbers.
  double rescale = 1.0;
  if (!summary.file_units.empty()) {
    if (MmPerUnit(summary.file_units) == 0) {
      SINEW_THROW_INPUT() << path << ": " << where_units << " '" << summary.file_units
                          << "': expected mm, cm or m";
    }
    summary.units = summary.file_units;
    if (!options.units.empty() && options.units != summary.file_units) {
      if (!options.force_units) {
        SINEW_THROW_INPUT() << path << ": " << where_units << " says " << summary.file_units
                            << ", --units says " << options.units
                            << " (pass --force-units to read the numbers as " << options.units
                            << ")";
      }
      rescale = MmPerUnit(options.units) / MmPerUnit(summary.file_units);
      summary.units = options.units;
    }
  } else {
    if (options.units.empty()) {
      SINEW_THROW_INPUT() << path << ": the file does not state its units (no " << where_units
                          << "); declare them with --units mm|cm|m";
    }
    rescale = MmPerUnit(options.units);  // the reader took the numbers as mm
    summary.units = options.units;
  }
  // Rate.
  summary.fps = file.fps;
  summary.fps_source = "file";
  if (options.fps > 0) {
    if (!SameRate(options.fps, file.fps)) {
      if (!options.force_fps) {
        SINEW_THROW_INPUT() << path << ": the file's rate is " << file.fps << " fps, --fps says "
                            << options.fps << " (pass --force-fps to use " << options.fps << ")";
      }
      summary.fps_source = "declared (forced over the file's)";
    } else {
      summary.fps_source = "declared";
    }
    summary.fps = options.fps;
  }
  // Frames.
  const int file_last = file.first_frame + file.num_frames() - 1;
  const int first = options.first_frame ? *options.first_frame : file.first_frame;
  const int count = options.frame_count > 0 ? options.frame_count : file_last - first + 1;
  if (file.num_frames() == 0) SINEW_THROW_INPUT() << path << ": the file has no frames";
  if (first < file.first_frame || count <= 0 || int64_t(first) + count - 1 > file_last) {
    SINEW_THROW_INPUT() << path << ": frames " << first << ".."
                        << int64_t(first) + std::max(count, 1) - 1
                        << " are not all in the file (frames " << file.first_frame << ".."
                        << file_last << ")";
  }
  if (first < 0) {
    SINEW_THROW_INPUT() << path << ": the shot would start at frame " << first
                        << "; shot frames are >= 0: give --first-frame";
  }
  summary.first_frame = first;
  summary.frame_count = count;

  // Labels.
  std::set<std::string> in_file(file.markers.begin(), file.markers.end());
  for (const std::string& label : file.markers) {
    if (name_map.map.count(label)) continue;
    if (name_map.ignore.count(label)) {
      summary.ignored_labels.push_back(label);
    } else {
      summary.unmapped_labels.push_back(label);
    }
  }
  for (const auto& [label, marker] : name_map.map) {
    if (!in_file.count(label)) summary.missing.emplace_back(label, marker);
  }
  if ((!summary.unmapped_labels.empty() || !summary.missing.empty()) && !options.allow_missing) {
    std::ostringstream msg;
    msg << path << ": the labels do not match " << options.name_map_path << ":";
    if (!summary.unmapped_labels.empty()) {
      msg << " " << summary.unmapped_labels.size()
          << " label(s) in the file neither mapped nor ignored: " << Join(summary.unmapped_labels)
          << ";";
    }
    if (!summary.missing.empty()) {
      std::vector<std::string> items;
      for (const auto& [label, marker] : summary.missing)
        items.push_back(label + " (-> " + marker + ")");
      msg << " " << summary.missing.size()
          << " mapped label(s) missing from the file: " << Join(items) << ";";
    }
    msg << " map or ignore them, or pass --allow-missing to import without them";
    SINEW_THROW_INPUT() << msg.str();
  }

  // The imported markers, in layout order, in sinew's axes and millimetres.
  const Eigen::Matrix3d A = ParseAxes(options.axes);
  summary.axes = A;
  summary.mirrored = A.determinant() < 0;
  std::map<std::string, std::string> label_of;
  for (const auto& [label, marker] : name_map.map) label_of[marker] = label;
  std::vector<std::string> names;
  std::vector<int> source_index, layout_index;
  for (int li = 0; li < layout.layout.size(); ++li) {
    const std::string& marker = layout.layout.markers[li].name;
    auto it = label_of.find(marker);
    if (it == label_of.end()) {
      summary.layout_markers_not_mapped.push_back(marker);
      continue;
    }
    const int k = file.MarkerIndex(it->second);
    if (k < 0) continue;  // missing, listed above
    names.push_back(marker);
    source_index.push_back(k);
    layout_index.push_back(li);
  }
  if (names.empty()) {
    SINEW_THROW_INPUT() << path << ": no label of the file maps onto a marker of " << layout.path;
  }
  Tracks3d rig;
  rig.fps = summary.fps;
  rig.first_frame = first;
  rig.Resize(count, names);
  const double to_mm = rescale;
  for (int m = 0; m < rig.num_markers(); ++m) {
    long valid = 0;
    for (int f = 0; f < count; ++f) {
      const int row = first + f - file.first_frame;
      if (!file.Valid(row, source_index[m])) continue;
      rig.Set(f, m, A * file.Position(row, source_index[m]) * to_mm,
              file.residual(row, source_index[m]) * to_mm);
      ++valid;
    }
    if (valid == 0) summary.labels_without_samples.push_back(label_of[names[m]]);
    summary.valid_samples += valid;
  }
  summary.markers = rig.num_markers();

  // Checks against the actor's neutral, and stabilisation.
  Eigen::MatrixX3d neutral_rows;
  std::vector<std::string> stable_names;
  std::vector<int> stable_rows;
  if (layout.has_neutral) {
    neutral_rows.resize(rig.num_markers(), 3);
    for (int m = 0; m < rig.num_markers(); ++m) {
      neutral_rows.row(m) = layout.neutral_markers.row(layout_index[m]);
      if (layout.layout.markers[layout_index[m]].stable) {
        stable_names.push_back(names[m]);
        stable_rows.push_back(m);
      }
    }
    summary.scale_ratio = ScaleRatio(rig, neutral_rows);
    if (summary.scale_ratio && (*summary.scale_ratio > options.max_scale_ratio ||
                                *summary.scale_ratio < 1.0 / options.max_scale_ratio)) {
      char ratio[32];
      std::snprintf(ratio, sizeof(ratio), "%.4g", *summary.scale_ratio);
      SINEW_THROW_INPUT() << path << ": read as " << summary.units << ", the markers spread "
                          << ratio << " times as wide as on the actor's neutral (" << layout.path
                          << "): the units are wrong (" << where_units << ": "
                          << (summary.file_units.empty() ? std::string("none") : summary.file_units)
                          << ")";
    }
  }
  Tracks3d head = rig;
  StabilizationResult stabilization;
  if (options.space == MarkerSpace::kRig) {
    if (!layout.has_neutral) {
      SINEW_THROW_INPUT()
          << "--space rig: stabilisation needs the actor's neutral, and " << DirName(layout.path)
          << " has no actor.json (give the markers.json of an actor package, or --space head "
             "for markers already in the actor's head space)";
    }
    if (stable_names.size() < 3) {
      SINEW_THROW_INPUT()
          << "--space rig: stabilisation needs at least 3 of the layout's stable markers, and the "
             "file gives "
          << stable_names.size() << " (map the studio's forehead, nose-bridge and temple markers, "
          << "or use --space head)";
    }
    StabilizationOptions so;
    so.smoothing_frames = options.smoothing_frames;
    so.threads = options.threads;
    Eigen::MatrixX3d stable_in_head(stable_rows.size(), 3);
    for (size_t i = 0; i < stable_rows.size(); ++i)
      stable_in_head.row(i) = neutral_rows.row(stable_rows[i]);
    stabilization = Stabilize(so, rig, stable_names, stable_in_head);
    std::vector<double> rms;
    for (int f = 0; f < stabilization.num_frames(); ++f) {
      if (stabilization.Valid(f)) rms.push_back(stabilization.rms_mm[f]);
    }
    summary.stabilized = true;
    summary.stable_markers = int(stable_names.size());
    summary.frames_failed = stabilization.frames_failed;
    summary.median_stable_rms_mm = Median(rms);
    if (rms.empty()) {
      SINEW_THROW_INPUT() << path << ": no frame has 3 valid stable markers (" << Join(stable_names)
                          << "): nothing to stabilise on";
    }
    if (*summary.median_stable_rms_mm > options.max_stable_rms_mm) {
      SINEW_THROW_INPUT() << path << ": after stabilisation the stable markers sit "
                          << *summary.median_stable_rms_mm
                          << " mm (median RMS) from their neutral positions, over "
                          << options.max_stable_rms_mm << " mm: check --axes " << options.axes
                          << (summary.mirrored ? " (it mirrors the data)" : "")
                          << " and the name map";
    }
    head = stabilization.markers_in_head;
  } else if (layout.has_neutral && !stable_rows.empty()) {
    std::vector<double> rms;
    for (int f = 0; f < count; ++f) {
      double sum = 0;
      int n = 0;
      for (int m : stable_rows) {
        if (!rig.Valid(f, m)) continue;
        sum += (rig.Position(f, m) - neutral_rows.row(m).transpose()).squaredNorm();
        ++n;
      }
      if (n > 0) rms.push_back(std::sqrt(sum / n));
    }
    summary.stable_markers = int(stable_rows.size());
    summary.median_stable_rms_mm = Median(rms);
    if (summary.median_stable_rms_mm && *summary.median_stable_rms_mm > options.max_stable_rms_mm) {
      SINEW_THROW_INPUT()
          << "--space head: the stable markers (" << Join(stable_names) << ") sit "
          << *summary.median_stable_rms_mm << " mm (median RMS) from their neutral positions on "
          << "the actor, over " << options.max_stable_rms_mm
          << " mm: the markers are not in the actor's head space (use --space rig, or check "
             "--axes and the name map)";
    }
  }

  // Write.
  StagedDirectory out(options.out_dir);
  ShotInfo shot;
  shot.dir = out.path();
  shot.name = ShotName(options.name, options.out_dir);
  shot.fps = summary.fps;
  shot.first_frame = first;
  shot.frame_count = count;
  shot.markers = "markers.json";
  shot.markers3d = "markers3d.c3d";
  WriteMarkerLayout(JoinPath(out.path(), "markers.json"), layout.layout);
  WriteC3d(JoinPath(out.path(), "markers3d.c3d"), rig);
  WriteC3d(JoinPath(out.path(), "markers_head.c3d"), head);
  if (summary.stabilized)
    WriteHeadFromRig(JoinPath(out.path(), "head_from_rig.json"), stabilization);
  WriteShot(out.path(), shot);

  Json report = MakeJsonDocument(kReportFormat, kReportVersion);
  report["kind"] = "markers";
  report["source"] = path;
  report["name_map"] = options.name_map_path;
  report["layout"] = layout.path;
  report["units"] = {
      {"file", summary.file_units.empty() ? Json(nullptr) : Json(summary.file_units)},
      {"declared", options.units.empty() ? Json(nullptr) : Json(options.units)},
      {"used", summary.units},
      {"forced", !summary.file_units.empty() && !options.units.empty() &&
                     options.units != summary.file_units}};
  report["fps"] = {{"value", summary.fps}, {"source", summary.fps_source}};
  report["axes"] = {{"given", options.axes}, {"mirrored", summary.mirrored}};
  report["first_frame"] = first;
  report["frame_count"] = count;
  report["space"] = ToString(options.space);
  Json markers = Json::array();
  for (int m = 0; m < rig.num_markers(); ++m) {
    int valid = 0;
    for (int f = 0; f < count; ++f) valid += rig.Valid(f, m);
    markers.push_back(
        {{"marker", names[m]}, {"label", label_of[names[m]]}, {"valid_frames", valid}});
  }
  report["markers"] = markers;
  report["unmapped_labels"] = ListJson(summary.unmapped_labels);
  Json missing = Json::array();
  for (const auto& [label, marker] : summary.missing)
    missing.push_back({{"label", label}, {"marker", marker}});
  report["missing_labels"] = missing;
  report["ignored_labels"] = ListJson(summary.ignored_labels);
  report["labels_without_samples"] = ListJson(summary.labels_without_samples);
  report["layout_markers_not_mapped"] = ListJson(summary.layout_markers_not_mapped);
  report["checks"] = {{"neutral_found", summary.neutral_found},
                      {"scale_ratio", OptionalJson(summary.scale_ratio)},
                      {"stable_markers", summary.stable_markers},
                      {"median_stable_rms_mm", OptionalJson(summary.median_stable_rms_mm)}};
  if (summary.stabilized) {
    report["stabilization"] = {{"frames_failed", summary.frames_failed},
                               {"smoothing_frames", options.smoothing_frames}};
  }
  WriteJson(JoinPath(out.path(), kReportFile), report);
  out.Commit();
  return summary;
}

}  // namespace sinew
