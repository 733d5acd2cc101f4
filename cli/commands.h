#pragma once
// Registration of every subcommand; each lives in its own cli/<name>_command.cc.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

namespace sinew::cli {

// Thrown by a command callback to end with a given exit code (1: finished but flagged).
struct ExitCode {
  int code;
};

// A printed measurement that may be missing (negative = none): "0.123 mm" or "none".
inline std::string MmOrNone(double value_mm) {
  if (!(value_mm >= 0)) return "none";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.3f mm", value_mm);
  return buf;
}

void AddInfoCommand(CLI::App& app);
void AddSynthCommand(CLI::App& app);
void AddCalibrateCommand(CLI::App& app);
void AddTracksCommand(CLI::App& app);
void AddTrackCommand(CLI::App& app);
void AddTriangulateCommand(CLI::App& app);
void AddTrainCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
void AddSolveCommand(CLI::App& app);
void AddEvalCommand(CLI::App& app);
void AddExportCommand(CLI::App& app);
void AddReviewCommand(CLI::App& app);
void AddActorCommand(CLI::App& app);
void AddDatasetCommand(CLI::App& app);
void AddFitMeshCommand(CLI::App& app);
void AddShotCommand(CLI::App& app);
void AddFarmCommand(CLI::App& app);
void AddCharacterCommand(CLI::App& app);

inline void AddAllCommands(CLI::App& app) {
  AddInfoCommand(app);
  AddSynthCommand(app);
  AddCalibrateCommand(app);
  AddShotCommand(app);
  AddTracksCommand(app);
  AddTrackCommand(app);
  AddTriangulateCommand(app);
  AddTrainCommand(app);
  AddDemoCommand(app);
  AddSolveCommand(app);
  AddEvalCommand(app);
  AddExportCommand(app);
  AddReviewCommand(app);
  AddActorCommand(app);
  AddDatasetCommand(app);
  AddFitMeshCommand(app);
  AddFarmCommand(app);
  AddCharacterCommand(app);
}

}  // namespace sinew::cli
