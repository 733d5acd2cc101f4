// libFuzzer target for the OBJ readers (scripts/fuzz.sh builds and runs it): sinew's own
// ReadObjFile (actor and dataset import) and ReadMesh (OpenMesh's reader, behind `sinew info`,
// fit-mesh and the synthetic actor). Any input must parse or raise InputError; a crash, sanitizer
// report or any other exception is a bug. What parses is a valid mesh.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/logging.h"
#include "core/mesh.h"
#include "capture/stabilization.h"
#include "model/head_delivery.h"
#include "model/template_transfer.h"
#include "tests/fuzz/fuzz_input.h"

// head_delivery.cc's other functions use these (model/template_transfer.cc,
// capture/stabilization.cc, which bring most of model/ and capture/ with them); ReadObjFile and
// ReadMesh never do, so they trap here rather than link those folders in.
namespace sinew {
TriangleGrid TriangleGrid::Build(const Eigen::MatrixX3d&, const FaceMatrix&) { __builtin_trap(); }
bool IntersectRayTriangle(const Eigen::Vector3d&,
                          const Eigen::Vector3d&,
                          const Eigen::Vector3d&,
                          const Eigen::Vector3d&,
                          const Eigen::Vector3d&,
                          double*,
                          double*,
                          double*) {
  __builtin_trap();
}
Rigid3d WeightedKabsch(const Eigen::MatrixX3d&, const Eigen::MatrixX3d&, const Eigen::VectorXd&) {
  __builtin_trap();
}
}  // namespace sinew

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sinew::SetLogLevel(sinew::LogLevel::kError);
  return 0;
}

namespace {

void CheckMesh(const sinew::TriMesh& mesh) {
  if (!mesh.vertices.allFinite()) __builtin_trap();
  const int n = int(mesh.vertices.rows());
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.faces(f, k) < 0 || mesh.faces(f, k) >= n) __builtin_trap();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = sinew::fuzz::WriteInput("fuzz.obj", data, size);
  try {
    const sinew::ObjFile obj = sinew::ReadObjFile(path, 10.0);
    CheckMesh(obj.mesh);
    if (obj.face_labels.size() != size_t(obj.mesh.faces.rows()) && !obj.face_labels.empty()) {
      __builtin_trap();
    }
    for (const std::vector<int>& labels : obj.face_labels) {
      for (int l : labels) {
        if (l < 0 || l >= int(obj.labels.size())) __builtin_trap();
      }
    }
  } catch (const sinew::InputError&) {
  }
  try {
    CheckMesh(sinew::ReadMesh(path));
  } catch (const sinew::InputError&) {
  }
  return 0;
}
