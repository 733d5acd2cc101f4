// Writes small seed inputs for c3d_fuzz into the directory given as argv[1]: every processor and
// storage, analog channels, invalid points, more than 255 labels and a long frame range.
// Built and run by scripts/fuzz.sh only.
#include <cstdio>
#include <string>

#include "capture/c3d.h"
#include "core/file.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: c3d_seeds DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  int n = 0;
  for (int num_markers : {3, 300}) {
    sinew::Tracks3d t;
    t.fps = 100.0;
    t.first_frame = num_markers == 3 ? 1 : 70000;
    std::vector<std::string> names;
    for (int m = 0; m < num_markers; ++m) names.push_back("MK" + std::to_string(m));
    t.Resize(num_markers == 3 ? 4 : 1, names);
    for (int f = 0; f < t.num_frames(); ++f) {
      for (int m = 0; m < num_markers; ++m) {
        if ((f + m) % 4 == 3) continue;  // invalid
        t.Set(f, m, Eigen::Vector3d(10.0 * m + f, -20.5 * f, 0.25 * m + 1.0), 0.5 * (m % 3));
      }
    }
    for (auto processor :
         {sinew::C3dProcessor::kIntel, sinew::C3dProcessor::kDec, sinew::C3dProcessor::kMips}) {
      for (auto storage : {sinew::C3dStorage::kFloat, sinew::C3dStorage::kInt16}) {
        sinew::C3dWriteOptions options;
        options.processor = processor;
        options.storage = storage;
        options.analog_channels = num_markers == 3 ? 2 : 0;
        options.analog_samples_per_frame = 3;
        sinew::WriteC3d(dir + "/seed" + std::to_string(n++) + ".c3d", t, options);
      }
    }
  }
  return 0;
}
