// libFuzzer target for the puppet manifest, puppet.json (scripts/fuzz.sh builds and runs it).
// The input replaces puppet.json in a folder holding a small test puppet's arrays, so mutations
// meet real files. Any input must parse or raise InputError; a crash, sanitizer report or any
// other exception is a bug. What parses evaluates its rest mesh.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "model/puppet.h"
#include "tests/fuzz/fuzz_input.h"
#include "tests/testing/test_puppet.h"

namespace {
std::string PuppetDir() { return sinew::fuzz::ScratchDir() + "/puppet"; }
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sinew::SetLogLevel(sinew::LogLevel::kError);
  sinew::Puppet p = sinew::testing::MakeTestPuppet(12, 2, 2);
  sinew::WritePuppet(PuppetDir(), &p);
  // With SINEW_FUZZ_SEED_DIR set, writes the manifest as a seed there and stops.
  if (const char* seed_dir = std::getenv("SINEW_FUZZ_SEED_DIR")) {
    sinew::WriteFileAtomic(std::string(seed_dir) + "/puppet.json",
                           sinew::ReadFileToString(PuppetDir() + "/puppet.json"));
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  sinew::fuzz::WriteInput("puppet/puppet.json", data, size);
  sinew::Puppet p;
  try {
    p = sinew::ReadPuppet(PuppetDir());
  } catch (const sinew::InputError&) {
    return 0;
  }
  const Eigen::MatrixX3d rest =
      p.EvaluateMesh(sinew::PoseParameters::Zero(), Eigen::VectorXd::Zero(p.num_strains()));
  if (rest.rows() != p.neutral.rows()) __builtin_trap();
  return 0;
}
