#include "calibration/colmap_runner.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <utility>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "core/media.h"

extern char** environ;

namespace fs = std::filesystem;

namespace sinew {
namespace {

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" ||
         ext == ".bmp";
}

// Image names relative to `dir`, sorted, with '/' separators.
std::vector<std::string> ListImages(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_regular_file() && IsImageFile(it->path())) {
      names.push_back(fs::relative(it->path(), dir).generic_string());
    }
  }
  if (ec) SINEW_THROW_INPUT() << dir << ": cannot list images (" << ec.message() << ")";
  std::sort(names.begin(), names.end());
  return names;
}

// The last lines of the log, for error messages.
std::string LogTail(const std::string& log_path, int lines) {
  std::ifstream in(log_path);
  std::deque<std::string> tail;
  std::string line;
  while (std::getline(in, line)) {
    tail.push_back(line);
    if (int(tail.size()) > lines) tail.pop_front();
  }
  std::string out;
  for (const std::string& l : tail) out += "\n  " + l;
  return out;
}

std::string Quoted(const std::string& s) {
  if (s.find_first_of(" \t'\"\\$") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs `binary args...` headless with stdout and stderr appended to `log_path`; throws InputError
// naming `step` and the log when it cannot start or exits non-zero.
void RunStep(const std::string& binary,
             const std::vector<std::string>& args,
             const std::string& step,
             const std::string& log_path) {
  std::string command_line = Quoted(binary);
  for (const std::string& a : args) command_line += " " + Quoted(a);
  {
    std::ofstream log(log_path, std::ios::app);
    log << "\n$ " << command_line << "\n";
  }
  SINEW_LOG(Debug) << "colmap: " << command_line;

  // Everything the child needs is built before fork (only async-signal-safe calls after it).
  std::vector<std::string> env_strings;
  for (char** e = environ; *e; ++e) {
    const std::string entry(*e);
    if (entry.rfind("QT_QPA_PLATFORM=", 0) == 0 || entry.rfind("GLOG_logtostderr=", 0) == 0) continue;
    env_strings.push_back(entry);
  }
  env_strings.push_back("QT_QPA_PLATFORM=offscreen");
  env_strings.push_back("GLOG_logtostderr=1");
  std::vector<char*> envp;
  for (std::string& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::vector<std::string> argv_strings = {binary};
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : argv_strings) argv.push_back(s.data());
  argv.push_back(nullptr);

  const int log_fd = ::open(log_path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (log_fd < 0) SINEW_THROW_INPUT() << log_path << ": cannot open the colmap log for writing";
  const int null_fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (null_fd >= 0) ::dup2(null_fd, 0);
    ::dup2(log_fd, 1);
    ::dup2(log_fd, 2);
    ::execve(argv[0], argv.data(), envp.data());
    ::_exit(127);
  }
  ::close(log_fd);
  if (null_fd >= 0) ::close(null_fd);
  if (pid < 0) SINEW_THROW_INPUT() << "colmap " << step << ": cannot start a process";
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) SINEW_THROW_INPUT() << "colmap " << step << ": lost the child process";
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::ostringstream why;
    if (WIFEXITED(status)) {
      why << "exit status " << WEXITSTATUS(status);
    } else {
      why << "signal " << WTERMSIG(status);
    }
    SINEW_THROW_INPUT() << "colmap " << step << " failed (" << why.str() << "); log " << log_path
                        << ", last lines:" << LogTail(log_path, 8);
  }
}

std::string JoinParams(const std::vector<double>& params) {
  std::ostringstream o;
  o.precision(17);
  for (size_t i = 0; i < params.size(); ++i) o << (i ? "," : "") << params[i];
  return o.str();
}

void WriteList(const std::string& path, const std::vector<std::string>& names) {
  std::string text;
  for (const std::string& n : names) text += n + "\n";
  WriteFileAtomic(path, text);
}

}  // namespace

void ColmapRunOptions::Check() const {
  if (image_dir.empty() || !IsDirectory(image_dir)) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.image_dir: '" << image_dir << "' is not a directory";
  }
  if (work_dir.empty()) SINEW_THROW_INPUT() << "ColmapRunOptions.work_dir: expected a folder";
  try {
    ColmapModelFromString(camera_model);
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.camera_model: " << e.what();
  }
  if (!std::isfinite(known_distance_mm) || known_distance_mm < 0) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.known_distance_mm: expected a distance >= 0 mm, got "
                        << known_distance_mm;
  }
  if (known_distance_mm > 0) {
    const bool by_camera = !scale_camera_a.empty() || !scale_camera_b.empty();
    if (by_camera && (scale_camera_a.empty() || scale_camera_b.empty() ||
                      scale_camera_a == scale_camera_b)) {
      SINEW_THROW_INPUT() << "ColmapRunOptions.scale_camera_a/b: expected two different camera "
                             "names, got '"
                          << scale_camera_a << "' and '" << scale_camera_b << "'";
    }
    if (!by_camera && scale_point_a == scale_point_b) {
      SINEW_THROW_INPUT() << "ColmapRunOptions.scale_point_a/b: a known distance needs two "
                             "different cameras or two different point ids";
    }
  }
  if (threads == 0 || threads < -1) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.threads: expected -1 (all cores) or a positive count, got "
                        << threads;
  }
  if (max_image_size < 16) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.max_image_size: expected at least 16 px, got "
                        << max_image_size;
  }
  if (max_num_features < 16) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.max_num_features: expected at least 16, got "
                        << max_num_features;
  }
  if (min_registered_images < 2) {
    SINEW_THROW_INPUT() << "ColmapRunOptions.min_registered_images: expected at least 2, got "
                        << min_registered_images;
  }
  for (const Camera& c : known_intrinsics.cameras) c.Check();
}

std::string FindColmap(const std::string& colmap_binary) {
  if (colmap_binary.empty()) return "";
  if (colmap_binary.find('/') != std::string::npos) {
    return ::access(colmap_binary.c_str(), X_OK) == 0 ? colmap_binary : "";
  }
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "/usr/local/bin:/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) dir = ".";
    const std::string candidate = dir + "/" + colmap_binary;
    if (::access(candidate.c_str(), X_OK) == 0 && !IsDirectory(candidate)) return candidate;
  }
  return "";
}

void ReframeReconstruction(int camera_index, double scale, ColmapReconstruction* reconstruction) {
  std::vector<Camera>& cameras = reconstruction->calibration.cameras;
  SINEW_CHECK(camera_index >= 0 && camera_index < int(cameras.size())) << camera_index;
  SINEW_CHECK(scale > 0) << scale;
  // new_from_old maps old rig coordinates to the reference camera's, scaled.
  const Rigid3d ref_from_old = cameras[camera_index].cam_from_rig;
  const Rigid3d old_from_ref = ref_from_old.Inverse();
  for (Camera& c : cameras) {
    Rigid3d cam_from_ref = c.cam_from_rig * old_from_ref;
    cam_from_ref.translation *= scale;
    c.cam_from_rig = cam_from_ref;
  }
  cameras[camera_index].cam_from_rig = Rigid3d();
  for (ColmapPoint& p : reconstruction->points) p.point_in_rig = scale * (ref_from_old * p.point_in_rig);
}

ColmapRunSummary RunColmap(const ColmapRunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  const std::string binary = FindColmap(options.colmap_binary);
  if (binary.empty()) {
    SINEW_THROW_INPUT() << "colmap is not installed ('" << options.colmap_binary
                        << "' not found on PATH); install it with: apt-get install colmap";
  }
  const std::vector<std::string> images = ListImages(options.image_dir);
  if (int(images.size()) < options.min_registered_images) {
    SINEW_THROW_INPUT() << options.image_dir << ": found " << images.size()
                        << " images (png, jpg, tif, bmp); structure from motion needs at least "
                        << options.min_registered_images;
  }
  const std::vector<std::string> names = CameraNamesFromImageNames(images);
  std::map<std::string, std::string> name_of_image;
  for (size_t i = 0; i < images.size(); ++i) name_of_image[images[i]] = names[i];

  MakeDirectories(options.work_dir);
  const std::string database = JoinPath(options.work_dir, "database.db");
  const std::string sparse = JoinPath(options.work_dir, "sparse");
  const std::string log_path = JoinPath(options.work_dir, "colmap.log");
  std::error_code ec;
  fs::remove(database, ec);
  fs::remove_all(sparse, ec);
  MakeDirectories(sparse);
  WriteFileAtomic(log_path, "");

  const std::string threads = std::to_string(options.threads);
  const std::vector<std::string> extractor_common = {
      "feature_extractor", "--database_path", database, "--image_path", options.image_dir,
      "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", threads,
      "--SiftExtraction.max_image_size", std::to_string(options.max_image_size),
      "--SiftExtraction.max_num_features", std::to_string(options.max_num_features)};

  // Known cameras: one extraction per set of identical intrinsics, each set one COLMAP camera
  // (it is fixed or refined as one; sinew still gets one camera per image).
  std::vector<std::string> unknown;
  std::map<std::string, std::pair<std::vector<std::string>, std::vector<std::string>>> known_sets;
  int num_known = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    const int k = options.known_intrinsics.Find(names[i]);
    if (k < 0) {
      unknown.push_back(images[i]);
      continue;
    }
    const Camera& known = options.known_intrinsics.cameras[k];
    const std::string image_path = JoinPath(options.image_dir, images[i]);
    const cv::Mat probe = media::ReadImage(image_path, cv::IMREAD_UNCHANGED);
    if (probe.empty()) SINEW_THROW_INPUT() << image_path << ": cannot read image";
    if (probe.cols != known.width || probe.rows != known.height) {
      SINEW_THROW_INPUT() << image_path << ": image is " << probe.cols << "x" << probe.rows
                          << " but the known intrinsics of camera '" << known.name << "' are for "
                          << known.width << "x" << known.height;
    }
    ColmapModel model;
    std::vector<double> params;
    CameraToColmap(known, &model, &params);
    const std::vector<std::string> reader = {"--ImageReader.single_camera", "1",
                                             "--ImageReader.camera_model", ToString(model),
                                             "--ImageReader.camera_params", JoinParams(params)};
    const std::string key = reader[3] + " " + reader[5];
    known_sets[key].first = reader;
    known_sets[key].second.push_back(images[i]);
    ++num_known;
  }
  int set_index = 0;
  for (const auto& [key, set] : known_sets) {
    const std::string list =
        JoinPath(options.work_dir, "images_known_" + std::to_string(set_index++) + ".txt");
    WriteList(list, set.second);
    std::vector<std::string> args = extractor_common;
    args.insert(args.end(), {"--image_list_path", list});
    args.insert(args.end(), set.first.begin(), set.first.end());
    RunStep(binary, args, "feature_extractor (known intrinsics: " + key + ")", log_path);
  }
  if (!unknown.empty()) {
    const std::string list = JoinPath(options.work_dir, "images_unknown.txt");
    WriteList(list, unknown);
    std::vector<std::string> args = extractor_common;
    args.insert(args.end(), {"--image_list_path", list, "--ImageReader.camera_model",
                             options.camera_model});
    // Without single_camera, COLMAP would still share a camera between images alike in size.
    if (options.single_camera) {
      args.insert(args.end(), {"--ImageReader.single_camera", "1"});
    } else {
      args.insert(args.end(), {"--ImageReader.single_camera_per_image", "1"});
    }
    RunStep(binary, args, "feature_extractor", log_path);
  }
  RunStep(binary,
          {"exhaustive_matcher", "--database_path", database, "--SiftMatching.use_gpu", "0",
           "--SiftMatching.num_threads", threads},
          "exhaustive_matcher", log_path);
  const bool fixed = unknown.empty() && num_known > 0;
  std::vector<std::string> mapper = {"mapper", "--database_path", database, "--image_path",
                                     options.image_dir, "--output_path", sparse,
                                     "--Mapper.num_threads", threads};
  if (fixed) {
    mapper.insert(mapper.end(), {"--Mapper.ba_refine_focal_length", "0",
                                 "--Mapper.ba_refine_principal_point", "0",
                                 "--Mapper.ba_refine_extra_params", "0"});
  }
  RunStep(binary, mapper, "mapper", log_path);

  // The mapper writes sparse/0, sparse/1, ... for disconnected parts: keep the largest.
  ColmapRunSummary summary;
  ColmapImportOptions import;
  import.format = ColmapFormat::kBinary;
  size_t best_size = 0;
  std::vector<std::string> models;
  for (const auto& entry : fs::directory_iterator(sparse, ec)) {
    if (entry.is_directory() && FileExists(JoinPath(entry.path().string(), "cameras.bin"))) {
      models.push_back(entry.path().string());
    }
  }
  std::sort(models.begin(), models.end());
  for (const std::string& dir : models) {
    ColmapReconstruction rec = ReadColmapModel(dir, import);
    if (rec.calibration.cameras.size() > best_size) {
      best_size = rec.calibration.cameras.size();
      summary.reconstruction = std::move(rec);
      summary.model_dir = dir;
    }
  }
  if (int(best_size) < options.min_registered_images) {
    SINEW_THROW_INPUT() << "colmap mapper registered " << best_size << " of " << images.size()
                        << " images (need " << options.min_registered_images
                        << "); too little texture or overlap? log " << log_path
                        << ", last lines:" << LogTail(log_path, 8);
  }
  ColmapReconstruction& rec = summary.reconstruction;
  // Names follow all images, not just the registered ones, so they match known_intrinsics.
  std::set<std::string> registered;
  for (size_t i = 0; i < rec.image_names.size(); ++i) {
    registered.insert(rec.image_names[i]);
    const auto it = name_of_image.find(rec.image_names[i]);
    if (it != name_of_image.end()) rec.calibration.cameras[i].name = it->second;
  }
  for (const std::string& image : images) {
    if (!registered.count(image)) summary.unregistered_images.push_back(image);
  }
  rec.calibration.Check();

  // Scale from the known distance, in COLMAP units before reframing.
  double scale = 1.0;
  if (options.known_distance_mm > 0) {
    Eigen::Vector3d a, b;
    std::string what;
    if (!options.scale_camera_a.empty()) {
      std::string registered_names;
      for (const Camera& c : rec.calibration.cameras) {
        registered_names += (registered_names.empty() ? "" : ", ") + c.name;
      }
      for (const std::string* n : {&options.scale_camera_a, &options.scale_camera_b}) {
        if (rec.calibration.Find(*n) < 0) {
          SINEW_THROW_INPUT() << "known distance: camera '" << *n
                              << "' is not in the reconstruction (registered: "
                              << registered_names << ")";
        }
      }
      a = rec.calibration.Get(options.scale_camera_a).Center();
      b = rec.calibration.Get(options.scale_camera_b).Center();
      what = "cameras '" + options.scale_camera_a + "' and '" + options.scale_camera_b + "'";
    } else {
      const ColmapPoint *pa = nullptr, *pb = nullptr;
      for (const ColmapPoint& p : rec.points) {
        if (p.id == options.scale_point_a) pa = &p;
        if (p.id == options.scale_point_b) pb = &p;
      }
      if (!pa || !pb) {
        SINEW_THROW_INPUT() << "known distance: point " << (pa ? options.scale_point_b : options.scale_point_a)
                            << " is not in the reconstruction " << summary.model_dir;
      }
      a = pa->point_in_rig;
      b = pb->point_in_rig;
      what = "points " + std::to_string(pa->id) + " and " + std::to_string(pb->id);
    }
    const double d = (a - b).norm();
    if (!(d > 1e-12)) SINEW_THROW_INPUT() << "known distance: " << what << " coincide in the model";
    scale = options.known_distance_mm / d;
  }
  int rig_index = -1;
  if (!options.rig_camera.empty()) {
    rig_index = rec.calibration.Find(options.rig_camera);
    if (rig_index < 0) {
      SINEW_THROW_INPUT() << "ColmapRunOptions.rig_camera: camera '" << options.rig_camera
                          << "' is not in the reconstruction";
    }
  } else {
    for (size_t i = 0; i < rec.calibration.cameras.size(); ++i) {
      if (rig_index < 0 || rec.calibration.cameras[i].name < rec.calibration.cameras[rig_index].name) {
        rig_index = int(i);
      }
    }
  }
  ReframeReconstruction(rig_index, scale, &rec);

  double error_sum = 0;
  for (const ColmapPoint& p : rec.points) error_sum += p.error_px;
  summary.mean_reprojection_error_px = rec.points.empty() ? 0 : error_sum / rec.points.size();
  summary.num_images = int(images.size());
  summary.scale_to_mm = scale;
  summary.intrinsics_fixed = fixed;
  summary.rig_camera = rec.calibration.cameras[rig_index].name;
  summary.log_path = log_path;
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew
