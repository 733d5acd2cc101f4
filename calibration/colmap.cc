#include "calibration/colmap.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include "core/error.h"
#include "core/file.h"

namespace fs = std::filesystem;

namespace sinew {
namespace {

// COLMAP's image coordinates put the top-left pixel centre at (0.5, 0.5).
constexpr double kColmapPixelShift = 0.5;
// POINT3D_ID of a 2D point with no 3D point: -1 in text, the all-ones uint64 in binary.
constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

struct ModelInfo {
  ColmapModel model;
  const char* name;
  int num_params;
};
constexpr ModelInfo kModels[] = {
    {ColmapModel::kSimplePinhole, "SIMPLE_PINHOLE", 3},
    {ColmapModel::kPinhole, "PINHOLE", 4},
    {ColmapModel::kSimpleRadial, "SIMPLE_RADIAL", 4},
    {ColmapModel::kRadial, "RADIAL", 5},
    {ColmapModel::kOpenCV, "OPENCV", 8},
    {ColmapModel::kOpenCVFisheye, "OPENCV_FISHEYE", 8},
    {ColmapModel::kFullOpenCV, "FULL_OPENCV", 12},
};
// COLMAP models sinew cannot represent, named in error messages.
const char* UnsupportedModelName(int64_t id) {
  switch (id) {
    case 7: return "FOV";
    case 8: return "SIMPLE_RADIAL_FISHEYE";
    case 9: return "RADIAL_FISHEYE";
    case 10: return "THIN_PRISM_FISHEYE";
    default: return nullptr;
  }
}
std::string SupportedModelList() {
  std::string list;
  for (const ModelInfo& m : kModels) list += (list.empty() ? "" : ", ") + std::string(m.name);
  return list;
}

// Everything below "Raw" is COLMAP's own data, ids and pixel convention unchanged.
struct RawCamera {
  uint32_t id = 0;
  ColmapModel model = ColmapModel::kPinhole;
  uint64_t width = 0, height = 0;
  std::vector<double> params;
};
struct RawImage {
  uint32_t id = 0;
  Eigen::Vector4d qvec = Eigen::Vector4d::Zero();  // w, x, y, z
  Eigen::Vector3d tvec = Eigen::Vector3d::Zero();
  uint32_t camera_id = 0;
  std::string name;
  std::vector<Eigen::Vector2d> xys;
  std::vector<uint64_t> point3D_ids;
};
struct RawPoint {
  uint64_t id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> rgb = {0, 0, 0};
  double error = 0;
  std::vector<std::pair<uint32_t, uint32_t>> track;  // image_id, point2D_idx
};
struct RawModel {
  std::map<uint32_t, RawCamera> cameras;
  std::map<uint32_t, RawImage> images;
  std::map<uint64_t, RawPoint> points;
  std::string cameras_path, images_path, points_path;
};

bool ModelFromId(int64_t id, ColmapModel* model) {
  for (const ModelInfo& m : kModels) {
    if (int64_t(m.model) == id) {
      *model = m.model;
      return true;
    }
  }
  return false;
}

// ---------------------------------------------------------------------------------------------
// Binary files: a bounds-checked little-endian cursor over the whole file.

class ByteReader {
 public:
  explicit ByteReader(const std::string& path) : path_(path), data_(ReadFileToString(path)) {}

  uint64_t U64(const char* what) { return Unsigned(8, what); }
  uint32_t U32(const char* what) { return uint32_t(Unsigned(4, what)); }
  int32_t I32(const char* what) { return int32_t(uint32_t(Unsigned(4, what))); }
  uint8_t U8(const char* what) { return uint8_t(Unsigned(1, what)); }
  double F64(const char* what) {
    const uint64_t bits = Unsigned(8, what);
    double v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  double Finite(const char* what) {
    const size_t at = pos_;
    const double v = F64(what);
    if (!std::isfinite(v)) {
      SINEW_THROW_INPUT() << path_ << ": byte " << at << ": " << what << " is not a finite number";
    }
    return v;
  }
  // A NUL-terminated string.
  std::string String(const char* what) {
    const size_t end = data_.find('\0', pos_);
    if (end == std::string::npos) Truncated(what);
    std::string s = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  // Checks that `count` records of at least `min_bytes` each can still follow.
  void CheckCount(uint64_t count, size_t min_bytes, const char* what) const {
    if (count > (data_.size() - pos_) / min_bytes) {
      SINEW_THROW_INPUT() << path_ << ": byte " << pos_ << ": " << what << " " << count
                          << " does not fit in the " << (data_.size() - pos_)
                          << " bytes left (truncated file or bad count)";
    }
  }
  void CheckEnd() const {
    if (pos_ != data_.size()) {
      SINEW_THROW_INPUT() << path_ << ": " << (data_.size() - pos_)
                          << " unexpected bytes after the last record at byte " << pos_;
    }
  }
  size_t pos() const { return pos_; }
  const std::string& path() const { return path_; }

 private:
  [[noreturn]] void Truncated(const char* what) const {
    SINEW_THROW_INPUT() << path_ << ": truncated file: byte " << pos_ << " of " << data_.size()
                        << ", reading " << what;
  }
  uint64_t Unsigned(int bytes, const char* what) {
    if (data_.size() - pos_ < size_t(bytes)) Truncated(what);
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= uint64_t(uint8_t(data_[pos_ + i])) << (8 * i);
    pos_ += bytes;
    return v;
  }

  std::string path_;
  std::string data_;
  size_t pos_ = 0;
};

class ByteWriter {
 public:
  void U64(uint64_t v) { Unsigned(v, 8); }
  void U32(uint32_t v) { Unsigned(v, 4); }
  void I32(int32_t v) { Unsigned(uint32_t(v), 4); }
  void U8(uint8_t v) { Unsigned(v, 1); }
  void F64(double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof v);
    Unsigned(bits, 8);
  }
  void String(const std::string& s) {
    data_ += s;
    data_ += '\0';
  }
  const std::string& data() const { return data_; }

 private:
  void Unsigned(uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) data_ += char((v >> (8 * i)) & 0xff);
  }
  std::string data_;
};

void ReadCamerasBinary(const std::string& path, RawModel* model) {
  ByteReader in(path);
  const uint64_t count = in.U64("number of cameras");
  // id 4 + model 4 + width 8 + height 8 + at least 3 params.
  in.CheckCount(count, 24 + 3 * 8, "number of cameras");
  for (uint64_t i = 0; i < count; ++i) {
    const size_t at = in.pos();
    RawCamera c;
    c.id = in.U32("CAMERA_ID");
    const int32_t model_id = in.I32("MODEL_ID");
    if (!ModelFromId(model_id, &c.model)) {
      const char* known = UnsupportedModelName(model_id);
      SINEW_THROW_INPUT() << path << ": byte " << at << ": camera " << c.id << ": "
                          << (known ? "unsupported camera model " + std::string(known)
                                    : "unknown camera model id " + std::to_string(model_id))
                          << " (supported: " << SupportedModelList() << ")";
    }
    c.width = in.U64("WIDTH");
    c.height = in.U64("HEIGHT");
    const int n = NumColmapParams(c.model);
    for (int k = 0; k < n; ++k) c.params.push_back(in.Finite("camera parameter"));
    if (!model->cameras.emplace(c.id, c).second) {
      SINEW_THROW_INPUT() << path << ": byte " << at << ": duplicate CAMERA_ID " << c.id;
    }
  }
  in.CheckEnd();
}

void ReadImagesBinary(const std::string& path, RawModel* model) {
  ByteReader in(path);
  const uint64_t count = in.U64("number of images");
  // id 4 + qvec 32 + tvec 24 + camera id 4 + name >= 1 + number of points2D 8.
  in.CheckCount(count, 73, "number of images");
  for (uint64_t i = 0; i < count; ++i) {
    const size_t at = in.pos();
    RawImage im;
    im.id = in.U32("IMAGE_ID");
    for (int k = 0; k < 4; ++k) im.qvec[k] = in.Finite("quaternion");
    for (int k = 0; k < 3; ++k) im.tvec[k] = in.Finite("translation");
    im.camera_id = in.U32("CAMERA_ID");
    im.name = in.String("image name");
    const uint64_t num_points = in.U64("number of points2D");
    in.CheckCount(num_points, 24, "number of points2D");
    im.xys.resize(num_points);
    im.point3D_ids.resize(num_points);
    for (uint64_t k = 0; k < num_points; ++k) {
      im.xys[k].x() = in.Finite("point2D x");
      im.xys[k].y() = in.Finite("point2D y");
      im.point3D_ids[k] = in.U64("POINT3D_ID");
    }
    if (!model->images.emplace(im.id, std::move(im)).second) {
      SINEW_THROW_INPUT() << path << ": byte " << at << ": duplicate IMAGE_ID";
    }
  }
  in.CheckEnd();
}

void ReadPointsBinary(const std::string& path, RawModel* model) {
  ByteReader in(path);
  const uint64_t count = in.U64("number of points3D");
  // id 8 + xyz 24 + rgb 3 + error 8 + track length 8.
  in.CheckCount(count, 51, "number of points3D");
  for (uint64_t i = 0; i < count; ++i) {
    const size_t at = in.pos();
    RawPoint p;
    p.id = in.U64("POINT3D_ID");
    for (int k = 0; k < 3; ++k) p.xyz[k] = in.Finite("point position");
    for (int k = 0; k < 3; ++k) p.rgb[k] = in.U8("colour");
    p.error = in.F64("error");
    const uint64_t length = in.U64("track length");
    in.CheckCount(length, 8, "track length");
    p.track.resize(length);
    for (auto& element : p.track) {
      element.first = in.U32("track IMAGE_ID");
      element.second = in.U32("track POINT2D_IDX");
    }
    if (!model->points.emplace(p.id, std::move(p)).second) {
      SINEW_THROW_INPUT() << path << ": byte " << at << ": duplicate POINT3D_ID";
    }
  }
  in.CheckEnd();
}

// ---------------------------------------------------------------------------------------------
// Text files.

class TextReader {
 public:
  explicit TextReader(const std::string& path) : path_(path) {
    std::istringstream in(ReadFileToString(path));
    std::string line;
    while (std::getline(in, line)) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      lines_.push_back(line);
    }
  }
  // The next line that is neither empty nor a comment; false at the end.
  bool NextData(std::vector<std::string>* tokens) {
    while (next_ < lines_.size()) {
      const std::string& line = lines_[next_++];
      const size_t first = line.find_first_not_of(" \t");
      if (first == std::string::npos || line[first] == '#') continue;
      *tokens = Split(line);
      return true;
    }
    return false;
  }
  // The very next line, whatever it holds (an image's POINTS2D line may be empty).
  bool NextRaw(std::vector<std::string>* tokens) {
    if (next_ >= lines_.size()) return false;
    *tokens = Split(lines_[next_++]);
    return true;
  }
  // The current line's text from token `first_token` on (an image name may hold spaces).
  std::string Rest(size_t first_token) const {
    std::istringstream in(lines_[next_ - 1]);
    std::string word;
    for (size_t i = 0; i < first_token && in >> word; ++i) {
    }
    std::string rest;
    std::getline(in, rest);
    const size_t a = rest.find_first_not_of(" \t"), b = rest.find_last_not_of(" \t");
    return a == std::string::npos ? "" : rest.substr(a, b - a + 1);
  }
  std::string Where() const { return path_ + ":" + std::to_string(next_); }

  int64_t Int(const std::string& token, const char* field, int64_t lo, int64_t hi) const {
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(token.c_str(), &end, 10);
    if (token.empty() || *end != '\0' || errno == ERANGE || v < lo || v > hi) {
      SINEW_THROW_INPUT() << Where() << ": " << field << ": expected an integer in [" << lo << ", "
                          << hi << "], got '" << token << "'";
    }
    return v;
  }
  double Double(const std::string& token, const char* field) const {
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (token.empty() || *end != '\0' || !std::isfinite(v)) {
      SINEW_THROW_INPUT() << Where() << ": " << field << ": expected a finite number, got '"
                          << token << "'";
    }
    return v;
  }

 private:
  static std::vector<std::string> Split(const std::string& line) {
    std::istringstream in(line);
    std::vector<std::string> tokens;
    std::string t;
    while (in >> t) tokens.push_back(t);
    return tokens;
  }
  std::string path_;
  std::vector<std::string> lines_;
  size_t next_ = 0;
};

constexpr int64_t kMaxU32 = std::numeric_limits<uint32_t>::max();
constexpr int64_t kMaxI64 = std::numeric_limits<int64_t>::max();

void ReadCamerasText(const std::string& path, RawModel* model) {
  TextReader in(path);
  std::vector<std::string> t;
  while (in.NextData(&t)) {
    if (t.size() < 4) {
      SINEW_THROW_INPUT() << in.Where() << ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got "
                          << t.size() << " fields";
    }
    RawCamera c;
    c.id = uint32_t(in.Int(t[0], "CAMERA_ID", 0, kMaxU32));
    try {
      c.model = ColmapModelFromString(t[1]);
    } catch (const InputError& e) {
      SINEW_THROW_INPUT() << in.Where() << ": " << e.what();
    }
    c.width = uint64_t(in.Int(t[2], "WIDTH", 0, kMaxI64));
    c.height = uint64_t(in.Int(t[3], "HEIGHT", 0, kMaxI64));
    const int n = NumColmapParams(c.model);
    if (int(t.size()) - 4 != n) {
      SINEW_THROW_INPUT() << in.Where() << ": model " << t[1] << " expects " << n
                          << " parameters, got " << (t.size() - 4);
    }
    for (int k = 0; k < n; ++k) c.params.push_back(in.Double(t[4 + k], "camera parameter"));
    if (!model->cameras.emplace(c.id, c).second) {
      SINEW_THROW_INPUT() << in.Where() << ": duplicate CAMERA_ID " << c.id;
    }
  }
}

void ReadImagesText(const std::string& path, RawModel* model) {
  TextReader in(path);
  std::vector<std::string> t;
  while (in.NextData(&t)) {
    if (t.size() < 10) {
      SINEW_THROW_INPUT() << in.Where()
                          << ": expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got "
                          << t.size() << " fields";
    }
    RawImage im;
    im.id = uint32_t(in.Int(t[0], "IMAGE_ID", 0, kMaxU32));
    for (int k = 0; k < 4; ++k) im.qvec[k] = in.Double(t[1 + k], "quaternion");
    for (int k = 0; k < 3; ++k) im.tvec[k] = in.Double(t[5 + k], "translation");
    im.camera_id = uint32_t(in.Int(t[8], "CAMERA_ID", 0, kMaxU32));
    im.name = in.Rest(9);
    const std::string header_where = in.Where();
    if (!in.NextRaw(&t)) {
      SINEW_THROW_INPUT() << header_where << ": truncated file: image " << im.id
                          << " has no POINTS2D line";
    }
    if (t.size() % 3 != 0) {
      SINEW_THROW_INPUT() << in.Where() << ": POINTS2D: expected X Y POINT3D_ID triplets, got "
                          << t.size() << " fields";
    }
    for (size_t k = 0; k < t.size(); k += 3) {
      im.xys.emplace_back(in.Double(t[k], "point2D x"), in.Double(t[k + 1], "point2D y"));
      const int64_t id = in.Int(t[k + 2], "POINT3D_ID", -1, kMaxI64);
      im.point3D_ids.push_back(id < 0 ? kInvalidPoint3DId : uint64_t(id));
    }
    if (model->images.count(im.id)) {
      SINEW_THROW_INPUT() << header_where << ": duplicate IMAGE_ID " << im.id;
    }
    model->images.emplace(im.id, std::move(im));
  }
}

void ReadPointsText(const std::string& path, RawModel* model) {
  TextReader in(path);
  std::vector<std::string> t;
  while (in.NextData(&t)) {
    if (t.size() < 8 || (t.size() - 8) % 2 != 0) {
      SINEW_THROW_INPUT() << in.Where()
                          << ": expected POINT3D_ID X Y Z R G B ERROR and (IMAGE_ID POINT2D_IDX) "
                             "pairs, got "
                          << t.size() << " fields";
    }
    RawPoint p;
    p.id = uint64_t(in.Int(t[0], "POINT3D_ID", 0, kMaxI64));
    for (int k = 0; k < 3; ++k) p.xyz[k] = in.Double(t[1 + k], "point position");
    for (int k = 0; k < 3; ++k) p.rgb[k] = uint8_t(in.Int(t[4 + k], "colour", 0, 255));
    p.error = in.Double(t[7], "ERROR");
    for (size_t k = 8; k < t.size(); k += 2) {
      p.track.emplace_back(uint32_t(in.Int(t[k], "track IMAGE_ID", 0, kMaxU32)),
                           uint32_t(in.Int(t[k + 1], "track POINT2D_IDX", 0, kMaxU32)));
    }
    if (!model->points.emplace(p.id, std::move(p)).second) {
      SINEW_THROW_INPUT() << in.Where() << ": duplicate POINT3D_ID " << t[0];
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Names.

std::string Stem(const std::string& image_name) {
  const fs::path p(image_name);
  return p.stem().string();
}
std::string Folder(const std::string& image_name) {
  return fs::path(image_name).parent_path().filename().string();
}
// The name without extension, separators as '_' (a valid camera name).
std::string Flattened(const std::string& image_name) {
  fs::path p(image_name);
  std::string s = (p.parent_path() / p.stem()).string();
  for (char& ch : s) {
    if (ch == '/' || ch == '\\') ch = '_';
  }
  return s;
}
// Uses `preferred[i]` where unique, else `fallback[i]`, else `fallback[i]_<id>`.
std::vector<std::string> UniqueNames(const std::vector<std::string>& preferred,
                                     const std::vector<std::string>& fallback,
                                     const std::vector<uint32_t>& ids) {
  std::map<std::string, int> count;
  for (const std::string& n : preferred) ++count[n];
  std::vector<std::string> names(preferred.size());
  for (size_t i = 0; i < preferred.size(); ++i) {
    names[i] = (count[preferred[i]] == 1 && !preferred[i].empty()) ? preferred[i] : fallback[i];
    if (names[i].empty()) names[i] = "image";
  }
  std::map<std::string, int> final_count;
  for (const std::string& n : names) ++final_count[n];
  for (size_t i = 0; i < names.size(); ++i) {
    if (final_count[names[i]] > 1) names[i] += "_" + std::to_string(ids[i]);
  }
  return names;
}

// ---------------------------------------------------------------------------------------------
// Raw COLMAP model -> sinew.

Rigid3d PoseFromColmap(const RawImage& im, const std::string& path, double scale) {
  const double norm = im.qvec.norm();
  if (!(norm > 1e-12)) {
    SINEW_THROW_INPUT() << path << ": image " << im.id << " ('" << im.name
                        << "'): quaternion QW QX QY QZ is zero";
  }
  const Eigen::Quaterniond q(im.qvec[0] / norm, im.qvec[1] / norm, im.qvec[2] / norm,
                             im.qvec[3] / norm);
  return Rigid3d(q.toRotationMatrix(), scale * im.tvec);
}

ColmapReconstruction Convert(const RawModel& raw, const ColmapImportOptions& options) {
  ColmapReconstruction out;
  // Image ids in ascending order (std::map) give a deterministic camera order.
  std::vector<const RawImage*> images;
  for (const auto& [id, im] : raw.images) {
    if (!raw.cameras.count(im.camera_id)) {
      SINEW_THROW_INPUT() << raw.images_path << ": image " << id << " ('" << im.name
                          << "') refers to CAMERA_ID " << im.camera_id << ", which "
                          << raw.cameras_path << " does not define";
    }
    images.push_back(&im);
  }
  if (images.empty()) SINEW_THROW_INPUT() << raw.images_path << ": the model has no images";

  // Which sinew camera each image maps to.
  std::unordered_map<uint32_t, int> camera_of_image;
  std::vector<const RawImage*> camera_image;  // the image giving each sinew camera its pose
  std::vector<std::string> preferred, fallback;
  std::vector<uint32_t> name_ids;
  if (options.grouping == ColmapCameraGrouping::kPerImage) {
    for (const RawImage* im : images) {
      camera_of_image[im->id] = int(camera_image.size());
      camera_image.push_back(im);
      preferred.push_back(Stem(im->name));
      fallback.push_back(Flattened(im->name));
      name_ids.push_back(im->id);
    }
  } else {
    std::map<uint32_t, const RawImage*> by_camera;
    for (const RawImage* im : images) {
      auto [it, inserted] = by_camera.emplace(im->camera_id, im);
      if (!inserted) {
        SINEW_THROW_INPUT() << raw.images_path << ": CAMERA_ID " << im->camera_id
                            << " has more than one image ('" << it->second->name << "', '"
                            << im->name
                            << "'); one camera per COLMAP camera needs one image per camera";
      }
    }
    for (const auto& [camera_id, im] : by_camera) {
      camera_of_image[im->id] = int(camera_image.size());
      camera_image.push_back(im);
      const std::string folder = Folder(im->name);
      preferred.push_back(folder.empty() ? Stem(im->name) : folder);
      fallback.push_back(Flattened(im->name));
      name_ids.push_back(camera_id);
    }
  }
  const std::vector<std::string> names = UniqueNames(preferred, fallback, name_ids);

  for (size_t i = 0; i < camera_image.size(); ++i) {
    const RawImage& im = *camera_image[i];
    const RawCamera& rc = raw.cameras.at(im.camera_id);
    const int64_t max_size = std::numeric_limits<int>::max();
    if (rc.width == 0 || rc.height == 0 || rc.width > uint64_t(max_size) ||
        rc.height > uint64_t(max_size)) {
      SINEW_THROW_INPUT() << raw.cameras_path << ": camera " << rc.id << ": bad image size "
                          << rc.width << "x" << rc.height;
    }
    Camera cam;
    try {
      cam = CameraFromColmap(rc.model, int(rc.width), int(rc.height), rc.params);
    } catch (const InputError& e) {
      SINEW_THROW_INPUT() << raw.cameras_path << ": camera " << rc.id << ": " << e.what();
    }
    cam.name = names[i];
    cam.cam_from_rig = PoseFromColmap(im, raw.images_path, options.scale_to_mm);
    try {
      cam.Check();
    } catch (const InputError& e) {
      SINEW_THROW_INPUT() << raw.cameras_path << " (camera " << rc.id << ", image '" << im.name
                          << "'): " << e.what();
    }
    out.calibration.cameras.push_back(cam);
    out.image_names.push_back(im.name);
  }

  const std::string& points_path = raw.points_path;
  for (const auto& [id, rp] : raw.points) {
    ColmapPoint p;
    p.id = id;
    p.point_in_rig = options.scale_to_mm * rp.xyz;
    p.rgb = rp.rgb;
    p.error_px = rp.error;
    for (const auto& [image_id, idx] : rp.track) {
      const auto im = raw.images.find(image_id);
      if (im == raw.images.end()) {
        SINEW_THROW_INPUT() << points_path << ": point " << id << ": track refers to IMAGE_ID "
                            << image_id << ", which " << raw.images_path << " does not define";
      }
      if (idx >= im->second.xys.size()) {
        SINEW_THROW_INPUT() << points_path << ": point " << id << ": POINT2D_IDX " << idx
                            << " out of range for image " << image_id << " ("
                            << im->second.xys.size() << " points2D)";
      }
      const auto cam = camera_of_image.find(image_id);
      // In kPerCamera grouping every image maps to a camera; kept for safety.
      if (cam == camera_of_image.end()) continue;
      ColmapObservation obs;
      obs.camera_index = cam->second;
      obs.pixel = im->second.xys[idx] - Eigen::Vector2d::Constant(kColmapPixelShift);
      p.track.push_back(obs);
    }
    out.points.push_back(std::move(p));
  }
  try {
    out.calibration.Check();
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << raw.images_path << ": " << e.what();
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// sinew -> raw COLMAP model.

RawModel ToRaw(const ColmapReconstruction& rec, const ColmapExportOptions& options) {
  const Calibration& calibration = rec.calibration;
  calibration.Check();
  if (calibration.cameras.empty()) SINEW_THROW_INPUT() << "COLMAP export: the calibration has no cameras";
  const bool use_names = rec.image_names.size() == calibration.cameras.size();
  RawModel raw;
  std::set<std::string> seen_names;
  for (size_t i = 0; i < calibration.cameras.size(); ++i) {
    const Camera& cam = calibration.cameras[i];
    RawCamera rc;
    rc.id = uint32_t(i + 1);
    CameraToColmap(cam, &rc.model, &rc.params);
    rc.width = uint64_t(cam.width);
    rc.height = uint64_t(cam.height);
    raw.cameras.emplace(rc.id, rc);

    RawImage im;
    im.id = uint32_t(i + 1);
    im.camera_id = rc.id;
    Eigen::Quaterniond q(cam.cam_from_rig.rotation);
    q.normalize();
    if (q.w() < 0) q.coeffs() *= -1;
    im.qvec = Eigen::Vector4d(q.w(), q.x(), q.y(), q.z());
    im.tvec = options.scale_from_mm * cam.cam_from_rig.translation;
    im.name = use_names ? rec.image_names[i] : cam.name + options.image_extension;
    if (im.name.empty() || im.name.find_first_of("\n\r") != std::string::npos ||
        !seen_names.insert(im.name).second) {
      SINEW_THROW_INPUT() << "COLMAP export: image name '" << im.name << "' of camera '"
                          << cam.name << "' is empty, repeated or holds a line break";
    }
    raw.images.emplace(im.id, im);
  }
  for (const ColmapPoint& p : rec.points) {
    RawPoint rp;
    rp.id = p.id;
    if (!p.point_in_rig.allFinite() || !std::isfinite(p.error_px)) {
      SINEW_THROW_INPUT() << "COLMAP export: point " << p.id << " has a non-finite position or error";
    }
    if (p.id > uint64_t(kMaxI64)) {
      SINEW_THROW_INPUT() << "COLMAP export: point id " << p.id << " is out of range";
    }
    rp.xyz = options.scale_from_mm * p.point_in_rig;
    rp.rgb = p.rgb;
    rp.error = p.error_px;
    for (const ColmapObservation& obs : p.track) {
      if (obs.camera_index < 0 || obs.camera_index >= int(calibration.cameras.size())) {
        SINEW_THROW_INPUT() << "COLMAP export: point " << p.id << " observed by camera index "
                            << obs.camera_index << ", but the calibration has "
                            << calibration.cameras.size() << " cameras";
      }
      if (!obs.pixel.allFinite()) {
        SINEW_THROW_INPUT() << "COLMAP export: point " << p.id << " has a non-finite observation";
      }
      RawImage& im = raw.images.at(uint32_t(obs.camera_index + 1));
      rp.track.emplace_back(im.id, uint32_t(im.xys.size()));
      im.xys.push_back(obs.pixel + Eigen::Vector2d::Constant(kColmapPixelShift));
      im.point3D_ids.push_back(p.id);
    }
    if (!raw.points.emplace(rp.id, rp).second) {
      SINEW_THROW_INPUT() << "COLMAP export: duplicate point id " << p.id;
    }
  }
  return raw;
}

// Text output with COLMAP's headers; 17 significant digits make doubles exact.
std::string CamerasText(const RawModel& raw) {
  std::ostringstream o;
  o.precision(17);
  o << "# Camera list with one line of data per camera:\n"
    << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    << "# Number of cameras: " << raw.cameras.size() << "\n";
  for (const auto& [id, c] : raw.cameras) {
    o << id << " " << ToString(c.model) << " " << c.width << " " << c.height;
    for (double v : c.params) o << " " << v;
    o << "\n";
  }
  return o.str();
}

std::string ImagesText(const RawModel& raw) {
  size_t observations = 0;
  for (const auto& [id, im] : raw.images) observations += im.xys.size();
  std::ostringstream o;
  o.precision(17);
  o << "# Image list with two lines of data per image:\n"
    << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
    << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
    << "# Number of images: " << raw.images.size()
    << ", mean observations per image: "
    << (raw.images.empty() ? 0.0 : double(observations) / raw.images.size()) << "\n";
  for (const auto& [id, im] : raw.images) {
    o << id;
    for (int k = 0; k < 4; ++k) o << " " << im.qvec[k];
    for (int k = 0; k < 3; ++k) o << " " << im.tvec[k];
    o << " " << im.camera_id << " " << im.name << "\n";
    for (size_t k = 0; k < im.xys.size(); ++k) {
      o << (k ? " " : "") << im.xys[k].x() << " " << im.xys[k].y() << " ";
      if (im.point3D_ids[k] == kInvalidPoint3DId) {
        o << -1;
      } else {
        o << im.point3D_ids[k];
      }
    }
    o << "\n";
  }
  return o.str();
}

std::string PointsText(const RawModel& raw) {
  size_t track_sum = 0;
  for (const auto& [id, p] : raw.points) track_sum += p.track.size();
  std::ostringstream o;
  o.precision(17);
  o << "# 3D point list with one line of data per point:\n"
    << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
    << "# Number of points: " << raw.points.size() << ", mean track length: "
    << (raw.points.empty() ? 0.0 : double(track_sum) / raw.points.size()) << "\n";
  for (const auto& [id, p] : raw.points) {
    o << id << " " << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " " << int(p.rgb[0])
      << " " << int(p.rgb[1]) << " " << int(p.rgb[2]) << " " << p.error;
    for (const auto& [image_id, idx] : p.track) o << " " << image_id << " " << idx;
    o << "\n";
  }
  return o.str();
}

std::string CamerasBinary(const RawModel& raw) {
  ByteWriter w;
  w.U64(raw.cameras.size());
  for (const auto& [id, c] : raw.cameras) {
    w.U32(id);
    w.I32(int32_t(c.model));
    w.U64(c.width);
    w.U64(c.height);
    for (double v : c.params) w.F64(v);
  }
  return w.data();
}

std::string ImagesBinary(const RawModel& raw) {
  ByteWriter w;
  w.U64(raw.images.size());
  for (const auto& [id, im] : raw.images) {
    w.U32(id);
    for (int k = 0; k < 4; ++k) w.F64(im.qvec[k]);
    for (int k = 0; k < 3; ++k) w.F64(im.tvec[k]);
    w.U32(im.camera_id);
    w.String(im.name);
    w.U64(im.xys.size());
    for (size_t k = 0; k < im.xys.size(); ++k) {
      w.F64(im.xys[k].x());
      w.F64(im.xys[k].y());
      w.U64(im.point3D_ids[k]);
    }
  }
  return w.data();
}

std::string PointsBinary(const RawModel& raw) {
  ByteWriter w;
  w.U64(raw.points.size());
  for (const auto& [id, p] : raw.points) {
    w.U64(id);
    for (int k = 0; k < 3; ++k) w.F64(p.xyz[k]);
    for (int k = 0; k < 3; ++k) w.U8(p.rgb[k]);
    w.F64(p.error);
    w.U64(p.track.size());
    for (const auto& [image_id, idx] : p.track) {
      w.U32(image_id);
      w.U32(idx);
    }
  }
  return w.data();
}

}  // namespace

std::vector<std::string> CameraNamesFromImageNames(const std::vector<std::string>& image_names) {
  std::vector<std::string> preferred, fallback;
  std::vector<uint32_t> ids;
  for (size_t i = 0; i < image_names.size(); ++i) {
    preferred.push_back(Stem(image_names[i]));
    fallback.push_back(Flattened(image_names[i]));
    ids.push_back(uint32_t(i + 1));
  }
  return UniqueNames(preferred, fallback, ids);
}

std::string ToString(ColmapModel model) {
  for (const ModelInfo& m : kModels) {
    if (m.model == model) return m.name;
  }
  SINEW_CHECK(false) << "unknown ColmapModel " << int(model);
  return "";
}

ColmapModel ColmapModelFromString(const std::string& name) {
  for (const ModelInfo& m : kModels) {
    if (name == m.name) return m.model;
  }
  for (int64_t id = 7; id <= 10; ++id) {
    if (name == UnsupportedModelName(id)) {
      SINEW_THROW_INPUT() << "unsupported COLMAP camera model " << name
                          << " (supported: " << SupportedModelList() << ")";
    }
  }
  SINEW_THROW_INPUT() << "unknown COLMAP camera model '" << name
                      << "' (supported: " << SupportedModelList() << ")";
}

int NumColmapParams(ColmapModel model) {
  for (const ModelInfo& m : kModels) {
    if (m.model == model) return m.num_params;
  }
  SINEW_CHECK(false) << "unknown ColmapModel " << int(model);
  return 0;
}

Camera CameraFromColmap(ColmapModel model, int width, int height, const std::vector<double>& p) {
  if (int(p.size()) != NumColmapParams(model)) {
    SINEW_THROW_INPUT() << "COLMAP model " << ToString(model) << " expects "
                        << NumColmapParams(model) << " parameters, got " << p.size();
  }
  Camera c;
  c.width = width;
  c.height = height;
  const double s = kColmapPixelShift;
  switch (model) {
    case ColmapModel::kSimplePinhole:
    case ColmapModel::kSimpleRadial:
    case ColmapModel::kRadial:
      c.fx = c.fy = p[0];
      c.cx = p[1] - s;
      c.cy = p[2] - s;
      break;
    default:
      c.fx = p[0];
      c.fy = p[1];
      c.cx = p[2] - s;
      c.cy = p[3] - s;
      break;
  }
  switch (model) {
    case ColmapModel::kSimplePinhole:
    case ColmapModel::kPinhole:
      c.model = CameraModel::kPinhole;
      c.distortion.clear();
      break;
    case ColmapModel::kSimpleRadial:
      c.model = CameraModel::kOpenCV;
      c.distortion = {p[3], 0, 0, 0, 0};
      break;
    case ColmapModel::kRadial:
      c.model = CameraModel::kOpenCV;
      c.distortion = {p[3], p[4], 0, 0, 0};
      break;
    case ColmapModel::kOpenCV:
      c.model = CameraModel::kOpenCV;
      c.distortion = {p[4], p[5], p[6], p[7], 0};
      break;
    case ColmapModel::kOpenCVFisheye:
      c.model = CameraModel::kFisheye;
      c.distortion = {p[4], p[5], p[6], p[7]};
      break;
    case ColmapModel::kFullOpenCV:
      if (p[9] == 0 && p[10] == 0 && p[11] == 0) {
        c.model = CameraModel::kOpenCV;
        c.distortion = {p[4], p[5], p[6], p[7], p[8]};
      } else {
        c.model = CameraModel::kFullOpenCV;
        c.distortion.assign(p.begin() + 4, p.end());
      }
      break;
  }
  return c;
}

void CameraToColmap(const Camera& camera, ColmapModel* model, std::vector<double>* params) {
  const double s = kColmapPixelShift;
  const std::vector<double>& d = camera.distortion;
  SINEW_CHECK_EQ(int(d.size()), NumDistortionParams(camera.model));
  *params = {camera.fx, camera.fy, camera.cx + s, camera.cy + s};
  switch (camera.model) {
    case CameraModel::kPinhole:
      *model = ColmapModel::kPinhole;
      break;
    case CameraModel::kOpenCV:
      if (d[4] == 0) {
        *model = ColmapModel::kOpenCV;
        params->insert(params->end(), d.begin(), d.begin() + 4);
      } else {
        *model = ColmapModel::kFullOpenCV;
        params->insert(params->end(), d.begin(), d.end());
        params->insert(params->end(), {0.0, 0.0, 0.0});
      }
      break;
    case CameraModel::kFullOpenCV:
      *model = ColmapModel::kFullOpenCV;
      params->insert(params->end(), d.begin(), d.end());
      break;
    case CameraModel::kFisheye:
      *model = ColmapModel::kOpenCVFisheye;
      params->insert(params->end(), d.begin(), d.end());
      break;
  }
}

void ColmapImportOptions::Check() const {
  if (!std::isfinite(scale_to_mm) || scale_to_mm <= 0) {
    SINEW_THROW_INPUT() << "ColmapImportOptions.scale_to_mm: expected a positive number, got "
                        << scale_to_mm;
  }
}

void ColmapExportOptions::Check() const {
  if (!std::isfinite(scale_from_mm) || scale_from_mm <= 0) {
    SINEW_THROW_INPUT() << "ColmapExportOptions.scale_from_mm: expected a positive number, got "
                        << scale_from_mm;
  }
  if (image_extension.find_first_of("/\\ \n\r") != std::string::npos) {
    SINEW_THROW_INPUT() << "ColmapExportOptions.image_extension: '" << image_extension
                        << "' must not hold separators or spaces";
  }
}

ColmapReconstruction ReadColmapModel(const std::string& model_dir,
                                     const ColmapImportOptions& options) {
  options.Check();
  if (!IsDirectory(model_dir)) {
    SINEW_THROW_INPUT() << model_dir << ": not a directory (expected a COLMAP sparse model folder)";
  }
  ColmapFormat format = options.format;
  if (format == ColmapFormat::kAuto) {
    if (FileExists(JoinPath(model_dir, "cameras.bin"))) {
      format = ColmapFormat::kBinary;
    } else if (FileExists(JoinPath(model_dir, "cameras.txt"))) {
      format = ColmapFormat::kText;
    } else {
      SINEW_THROW_INPUT() << model_dir
                          << ": no cameras.bin or cameras.txt (not a COLMAP sparse model folder)";
    }
  }
  const std::string ext = format == ColmapFormat::kBinary ? ".bin" : ".txt";
  RawModel raw;
  raw.cameras_path = JoinPath(model_dir, "cameras" + ext);
  raw.images_path = JoinPath(model_dir, "images" + ext);
  raw.points_path = JoinPath(model_dir, "points3D" + ext);
  for (const std::string* path : {&raw.cameras_path, &raw.images_path}) {
    if (!FileExists(*path)) SINEW_THROW_INPUT() << *path << ": missing file of the COLMAP model";
  }
  const bool has_points = FileExists(raw.points_path);
  if (format == ColmapFormat::kBinary) {
    ReadCamerasBinary(raw.cameras_path, &raw);
    ReadImagesBinary(raw.images_path, &raw);
    if (has_points) ReadPointsBinary(raw.points_path, &raw);
  } else {
    ReadCamerasText(raw.cameras_path, &raw);
    ReadImagesText(raw.images_path, &raw);
    if (has_points) ReadPointsText(raw.points_path, &raw);
  }
  return Convert(raw, options);
}

void WriteColmapModel(const std::string& model_dir,
                      const ColmapReconstruction& reconstruction,
                      const ColmapExportOptions& options) {
  options.Check();
  const RawModel raw = ToRaw(reconstruction, options);
  MakeDirectories(model_dir);
  const bool binary = options.format == ColmapFormat::kBinary;
  const std::string ext = binary ? ".bin" : ".txt", other = binary ? ".txt" : ".bin";
  WriteFileAtomic(JoinPath(model_dir, "cameras" + ext), binary ? CamerasBinary(raw) : CamerasText(raw));
  WriteFileAtomic(JoinPath(model_dir, "images" + ext), binary ? ImagesBinary(raw) : ImagesText(raw));
  WriteFileAtomic(JoinPath(model_dir, "points3D" + ext), binary ? PointsBinary(raw) : PointsText(raw));
  // A stale model of the other format would win (binary) or confuse readers: remove it.
  for (const char* stem : {"cameras", "images", "points3D"}) {
    std::error_code ec;
    fs::remove(JoinPath(model_dir, stem + other), ec);
  }
}

void WriteColmapModel(const std::string& model_dir,
                      const Calibration& calibration,
                      const ColmapExportOptions& options) {
  ColmapReconstruction reconstruction;
  reconstruction.calibration = calibration;
  WriteColmapModel(model_dir, reconstruction, options);
}

}  // namespace sinew
