#pragma once
// Jaw keys (paper §7.1: "artists can ... manually re-align the teeth"; DESIGN §5.11): frames
// where an artist fixed the jaw controls by hand, written by `sinew review` (from --key or the
// interactive viewer) and honoured by the pose step (`sinew solve --jaw-keys`).
//
// jaw_keys.json:
//   {"format": "sinew.jaw_keys", "version": 1,
//    "controls": ["open", "lateral", "protrusion"],
//    "keys": [{"frame": 12, "jaw_controls": [0.42, 0.0, 0.05]}, ...]}
// Frames are shot frame numbers (not rows); keys are sorted by frame and unique; controls are
// the puppet's three jaw controls, unitless, in the order of "controls".

#include <Eigen/Core>
#include <string>
#include <vector>

namespace sinew {

inline constexpr const char* kJawKeysFormat = "sinew.jaw_keys";
inline constexpr int kJawKeysVersion = 1;

struct JawKey {
  int frame = 0;
  Eigen::Vector3d jaw_controls = Eigen::Vector3d::Zero();  // open, lateral, protrusion
};

struct JawKeys {
  // Names of the three controls (as the puppet's jaw_controls).
  std::vector<std::string> controls = {"open", "lateral", "protrusion"};
  std::vector<JawKey> keys;  // sorted by frame, unique frames

  // Inserts or replaces the key of `frame`, keeping the order.
  void Set(int frame, const Eigen::Vector3d& jaw_controls);
  // Removes the key of `frame`; false if there was none.
  bool Remove(int frame);
  // The key of `frame`, or null.
  const JawKey* Find(int frame) const;
  int size() const { return int(keys.size()); }
  // Throws InputError (prefixed by `where`): not three distinct control names, non-finite
  // controls, unsorted or duplicate frames.
  void Check(const std::string& where) const;
  // Throws InputError (prefixed by `where`) when a key lies outside [first_frame, first_frame +
  // frame_count) or, with ranges given (3 [min, max] pairs, e.g. the puppet's control ranges),
  // when a control is outside its range.
  void CheckAgainst(const std::string& where,
                    int first_frame,
                    int frame_count,
                    const std::vector<std::pair<double, double>>& ranges = {}) const;
};

// Parses "FRAME:open,lateral,protrusion" (e.g. "120:0.4,0,0.05"); throws InputError naming the
// text and what was expected.
JawKey ParseJawKey(const std::string& text);

// Reads and checks jaw_keys.json; throws InputError naming the file and field.
JawKeys ReadJawKeys(const std::string& path);
// Checks and writes atomically.
void WriteJawKeys(const std::string& path, const JawKeys& keys);

}  // namespace sinew
