#pragma once
// File helpers: whole-file reads, atomic writes (temp + rename) and staged output directories.

#include <string>

namespace sinew {

// Reads a whole file; throws InputError naming `path` if it cannot be read.
std::string ReadFileToString(const std::string& path);
// Writes `contents` to `path` atomically: a temporary file beside it, then rename.
void WriteFileAtomic(const std::string& path, const std::string& contents);
// Creates `path` and its parents; throws InputError if that fails.
void MakeDirectories(const std::string& path);
bool FileExists(const std::string& path);
bool IsDirectory(const std::string& path);
// Joins path components with '/'.
std::string JoinPath(const std::string& a, const std::string& b);
std::string JoinPath(const std::string& a, const std::string& b, const std::string& c);
// The directory part of `path` ("." when none).
std::string DirName(const std::string& path);

// An output directory that appears only when complete: work is written under a hidden sibling
// (`.name.partial-<pid>`) and moved into place by Commit(). If destroyed before Commit() the
// partial directory is removed, so a failed run leaves nothing half-written.
class StagedDirectory {
 public:
  // `final_path` may exist already; with `replace` false that is an InputError.
  explicit StagedDirectory(std::string final_path, bool replace = true);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  // Where to write now.
  const std::string& path() const { return staging_path_; }
  const std::string& final_path() const { return final_path_; }
  // Replaces `final_path` with the staged directory.
  void Commit();

 private:
  std::string final_path_, staging_path_;
  bool committed_ = false;
};

}  // namespace sinew
