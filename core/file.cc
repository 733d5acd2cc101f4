#include "core/file.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace fs = std::filesystem;

namespace sinew {

std::string ReadFileToString(const std::string& path) {
  // A directory opens as a stream on Linux and reports a nonsense size.
  std::error_code ec;
  if (fs::is_directory(path, ec)) SINEW_THROW_INPUT() << path << ": is a directory, expected a file";
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) SINEW_THROW_INPUT() << path << ": cannot open file for reading";
  // One read into a buffer of the file's size: a string stream would grow by doubling and copy
  // the contents several times, which dominates loading a paper-scale puppet.
  const std::streamoff size = in.tellg();
  if (size > 0) {
    std::string contents(static_cast<size_t>(size), '\0');
    in.seekg(0);
    in.read(&contents[0], size);
    if (in.gcount() == size) return contents;
    in.clear();
  }
  in.seekg(0);  // size unknown (a pipe, /proc) or the file changed while reading
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) SINEW_THROW_INPUT() << path << ": read error";
  return ss.str();
}

void WriteFileAtomic(const std::string& path, const std::string& contents) {
  const std::string dir = DirName(path);
  if (!dir.empty() && dir != "." && !fs::exists(dir)) MakeDirectories(dir);
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) SINEW_THROW_INPUT() << path << ": cannot open file for writing";
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      SINEW_THROW_INPUT() << path << ": write failed (disk full?)";
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    SINEW_THROW_INPUT() << path << ": cannot move the written file into place";
  }
}

void MakeDirectories(const std::string& path) {
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec || !fs::is_directory(path)) {
    SINEW_THROW_INPUT() << path << ": cannot create directory (" << ec.message() << ")";
  }
}

bool FileExists(const std::string& path) { return fs::exists(path); }
bool IsDirectory(const std::string& path) { return fs::is_directory(path); }

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  if (a.back() == '/') return a + b;
  return a + "/" + b;
}

std::string JoinPath(const std::string& a, const std::string& b, const std::string& c) {
  return JoinPath(JoinPath(a, b), c);
}

std::string DirName(const std::string& path) {
  const fs::path p(path);
  const std::string parent = p.parent_path().string();
  return parent.empty() ? "." : parent;
}

StagedDirectory::StagedDirectory(std::string final_path, bool replace)
    : final_path_(std::move(final_path)) {
  while (final_path_.size() > 1 && final_path_.back() == '/') final_path_.pop_back();
  if (!replace && fs::exists(final_path_)) {
    SINEW_THROW_INPUT() << final_path_ << ": already exists";
  }
  const fs::path p(final_path_);
  const std::string parent = p.parent_path().string();
  if (!parent.empty()) MakeDirectories(parent);
  staging_path_ = (p.parent_path() / ("." + p.filename().string() + ".partial-" +
                                      std::to_string(::getpid())))
                      .string();
  std::error_code ec;
  fs::remove_all(staging_path_, ec);
  MakeDirectories(staging_path_);
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_path_, ec);
  }
}

void StagedDirectory::Commit() {
  SINEW_CHECK(!committed_) << "Commit() called twice";
  std::error_code ec;
  if (fs::exists(final_path_)) {
    const std::string old = staging_path_ + ".old";
    fs::rename(final_path_, old, ec);
    if (ec) SINEW_THROW_INPUT() << final_path_ << ": cannot replace (" << ec.message() << ")";
    fs::rename(staging_path_, final_path_, ec);
    if (ec) {
      fs::rename(old, final_path_, ec);
      SINEW_THROW_INPUT() << final_path_ << ": cannot move output into place";
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(staging_path_, final_path_, ec);
    if (ec) SINEW_THROW_INPUT() << final_path_ << ": cannot move output into place";
  }
  committed_ = true;
}

}  // namespace sinew
