// `sinew info FILE`: a summary of any sinew file (NPY, JSON, mesh, tracks) or package directory.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>

#include "capture/tracks.h"
#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/mesh.h"
#include "core/npy.h"

namespace sinew::cli {
namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = char(std::tolower(c));
  return s;
}

Json InfoOf(const std::string& path) {
  Json info;
  info["path"] = path;
  if (IsDirectory(path)) {
    info["kind"] = "directory";
    for (const char* f : {"actor.json", "dataset.json", "shot.json", "puppet.json", "curves.json"}) {
      if (FileExists(JoinPath(path, f))) info["contains"].push_back(InfoOf(JoinPath(path, f)));
    }
    return info;
  }
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": no such file";
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  if (ext == ".npy") {
    const NpyArray a = ReadNpy(path);
    info["kind"] = "npy";
    info["dtype"] = ToString(a.dtype);
    info["shape"] = a.shape;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    long non_finite = 0;
    for (int64_t i = 0; i < a.size(); ++i) {
      const double v = a.At(i);
      if (!std::isfinite(v)) {
        ++non_finite;
        continue;
      }
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    if (a.size() > non_finite) {
      info["min"] = lo;
      info["max"] = hi;
    }
    info["non_finite"] = non_finite;
  } else if (ext == ".json") {
    const Json j = ReadJson(path);
    info["kind"] = "json";
    info["format"] = JsonFormat(j);
    if (j.is_object() && j.contains("version")) info["version"] = j["version"];
    for (const char* key : {"cameras", "muscles", "markers", "clips", "frames", "channels"}) {
      if (j.is_object() && j.contains(key) && (j[key].is_array() || j[key].is_object())) {
        info["counts"][key] = j[key].size();
      }
    }
    for (const char* key : {"vertex_count", "fps", "frame_count", "name"}) {
      if (j.is_object() && j.contains(key)) info[key] = j[key];
    }
  } else if (ext == ".obj" || ext == ".ply" || ext == ".off") {
    const TriMesh m = ReadMesh(path);
    info["kind"] = "mesh";
    info["vertices"] = m.vertices.rows();
    info["triangles"] = m.faces.rows();
    const Eigen::Vector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
    info["bbox_min"] = ToJson(lo);
    info["bbox_max"] = ToJson(hi);
  } else if (ext == ".c3d" || ext == ".trc") {
    const Tracks3d t = ReadTracks3d(path);
    info["kind"] = "tracks3d";
    info["frames"] = t.num_frames();
    info["markers"] = t.num_markers();
    info["fps"] = t.fps;
    info["first_frame"] = t.first_frame;
    long valid = 0;
    for (int f = 0; f < t.num_frames(); ++f)
      for (int m = 0; m < t.num_markers(); ++m) valid += t.Valid(f, m);
    info["valid_samples"] = valid;
  } else if (ext == ".csv") {
    info["kind"] = "csv";
    const std::string text = ReadFileToString(path);
    info["lines"] = std::count(text.begin(), text.end(), '\n');
    info["header"] = text.substr(0, text.find('\n'));
  } else {
    SINEW_THROW_INPUT() << path << ": unknown file type '" << ext
                        << "' (expected .npy, .json, .obj, .ply, .c3d, .trc, .csv or a directory)";
  }
  return info;
}

void PrintText(const Json& info, int indent) {
  const std::string pad(indent, ' ');
  std::printf("%s%s: %s\n", pad.c_str(), info["path"].get<std::string>().c_str(),
              info["kind"].get<std::string>().c_str());
  for (auto it = info.begin(); it != info.end(); ++it) {
    if (it.key() == "path" || it.key() == "kind") continue;
    if (it.key() == "contains") {
      for (const Json& c : it.value()) PrintText(c, indent + 2);
      continue;
    }
    std::printf("%s  %s: %s\n", pad.c_str(), it.key().c_str(), it.value().dump().c_str());
  }
}

}  // namespace

void AddInfoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "Summarise a sinew file (NPY, JSON, mesh, tracks) or directory");
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("FILE", *path, "file or directory")->required();
  cmd->add_flag("--json", *json, "print JSON for machines");
  cmd->callback([path, json] {
    const Json info = InfoOf(*path);
    if (*json) {
      std::printf("%s\n", info.dump(2).c_str());
    } else {
      PrintText(info, 0);
    }
  });
}

}  // namespace sinew::cli
