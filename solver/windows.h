#pragma once
// Subsequence windows (DESIGN §5.8, paper §7.1): a long shot is split into overlapping windows that
// are solved independently (in parallel, or as separate farm tasks), checkpointed one file per
// window, and cross-faded in the overlaps with smoothstep weights.
//
// Frames here are shot-relative indices 0 … F−1; the shot's first frame is added only on export.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace sinew {

struct WindowOptions {
  // Frames per window.
  int length = 240;
  // Frames shared by neighbouring windows and cross-faded; 0 <= overlap, 2·overlap <= length.
  int overlap = 24;

  void Check() const;  // Throws InputError naming the bad field.
};

// Frames [begin, end) of the shot.
struct Window {
  int index = 0;
  int begin = 0;
  int end = 0;
  int size() const { return end - begin; }
  bool operator==(const Window& o) const {
    return index == o.index && begin == o.begin && end == o.end;
  }
};

// Splits F frames into windows of `length` starting every length − overlap frames. A shot of at
// most `length` frames is one window. The last window ends at F; if it would be shorter than
// 2·overlap its start moves back so it is exactly 2·overlap long (its overlap with the previous
// window then exceeds `overlap`). Every frame is covered, consecutive windows overlap by at least
// `overlap` frames, begins strictly increase, and no window is shorter than min(F, 2·overlap).
// Throws InputError if num_frames < 1 or the options are bad.
std::vector<Window> SplitIntoWindows(int num_frames, const WindowOptions& options);

// Cross-fade weights, one vector per window (window.size() entries). In the frames a window
// shares with its predecessor its weight rises as smoothstep((i + ½)/n) over the n shared frames,
// and falls symmetrically over the frames shared with its successor; elsewhere it is 1. Weights of
// the windows covering a frame are normalised to sum to 1. `windows` must be sorted by begin and
// cover [0, num_frames) (as SplitIntoWindows returns); otherwise InputError.
std::vector<Eigen::VectorXd> WindowBlendWeights(const std::vector<Window>& windows, int num_frames);

// Blends per-window results into one F × C track. `values[k]` is windows[k].size() × C.
// Columns are linear channels (strains, jaw controls, eye yaw/pitch: plain angles blend linearly)
// except the axis-angle triples starting at each entry of `rotation_columns` (columns j, j+1, j+2),
// which blend in the tangent space of the earliest covering window's rotation R0:
//   R = R0 · exp(Σ_k w_k log(R0ᵀ R_k)).
// The result is a pure function of its inputs (no threads), so it never depends on how the windows
// were solved. Throws InputError on mismatched sizes or non-finite values.
Eigen::MatrixXd BlendWindows(const std::vector<Window>& windows,
                             const std::vector<Eigen::MatrixXd>& values,
                             int num_frames,
                             const std::vector<int>& rotation_columns = {});

// One solved window as written to `solve/windows/window_%03d.json` (`sinew.solve_window` v1).
struct WindowCheckpoint {
  Window window;
  std::vector<std::string> channels;
  Eigen::MatrixXd values;  // window.size() × channels.size().
  double cost = 0;         // Final solver cost.
  int iterations = 0;
  double time_s = 0;       // Wall time of the window's solve, seconds.
  // Opaque fingerprint of what produced the window (puppet hash, options, shot); a resumed solve
  // reuses a checkpoint only when it matches.
  std::string signature;

  void Check() const;  // Sizes, names, finiteness; throws InputError.
};

// "<dir>/window_007.json".
std::string WindowCheckpointPath(const std::string& windows_dir, int index);
// Writes atomically (temporary file + rename), so a killed solve never leaves half a checkpoint.
void WriteWindowCheckpoint(const std::string& windows_dir, const WindowCheckpoint& checkpoint);
// Reads and validates a checkpoint file; throws InputError naming the file and field.
WindowCheckpoint ReadWindowCheckpoint(const std::string& path);

enum class CheckpointState { kMissing, kValid, kInvalid };
const char* ToString(CheckpointState state);

struct CheckpointStatus {
  CheckpointState state = CheckpointState::kMissing;
  std::string reason;  // Why it is invalid (unreadable, other frames, channels or signature).
};

// For `--resume`: the state of each window's checkpoint in `windows_dir`. A checkpoint is valid when
// it reads cleanly and its frames, channels and signature match what this solve would produce.
std::vector<CheckpointStatus> CheckWindowCheckpoints(const std::string& windows_dir,
                                                     const std::vector<Window>& windows,
                                                     const std::vector<std::string>& channels,
                                                     const std::string& signature);
// Window indices still to solve: all of them without `resume`, otherwise those whose checkpoint is
// missing or invalid.
std::vector<int> WindowsToSolve(const std::vector<CheckpointStatus>& status, bool resume);

}  // namespace sinew
