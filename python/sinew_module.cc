// The `sinew` Python module (pybind11): thin bindings over the libraries the `sinew` command
// line runs, so that a pipeline script and the CLI compute the same thing and fail with the same
// InputError messages (raised here as sinew.InputError, a ValueError). docs/python.md.
//
// Arrays: results are numpy arrays owning the Eigen storage they were computed into (moved, not
// copied); inputs are converted by pybind11 (no copy when already float64 and contiguous in the
// layout Eigen expects). Long calls (loading, evaluation, fitting, solving) release the GIL.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "capture/c3d.h"
#include "capture/tracks.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/logging.h"
#include "core/mesh.h"
#include "core/progress.h"
#include "export/curves.h"
#include "export/shot_solve.h"
#include "model/puppet.h"
#include "solver/fit_mesh.h"
#include "solver/solve.h"

namespace py = pybind11;

namespace sinew {
namespace {

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A JSON document as Python objects (dict, list, float, ...), through Python's json module.
py::object ToPython(const Json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

// An owning numpy array of `shape` over a moved std::vector (no copy).
template <typename T>
py::array_t<T> ToArray(std::vector<T>&& data, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<T>(std::move(data));
  py::capsule free(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owned->data(), free);
}

// ---- Options given as keyword arguments, by the CLI's option names with '_' for '-'. ----
template <typename Options>
using Setter = std::function<void(Options*, const py::handle&)>;

template <typename Options>
void ApplyKeywords(const char* what,
                   const std::map<std::string, Setter<Options>>& table,
                   const py::kwargs& kwargs,
                   Options* options) {
  for (const auto& item : kwargs) {
    const std::string name = py::str(item.first);
    auto it = table.find(name);
    if (it == table.end()) {
      std::string known;
      for (const auto& t : table) known += (known.empty() ? "" : ", ") + t.first;
      SINEW_THROW_INPUT() << what << ": unknown option '" << name << "' (known: " << known << ")";
    }
    try {
      it->second(options, item.second);
    } catch (const py::cast_error&) {
      SINEW_THROW_INPUT() << what << ": option '" << name << "' has the wrong type ("
                          << std::string(py::str(py::type::of(item.second))) << ")";
    }
  }
}

// Keyword → field of ShotSolveOptions; the names and meanings of `sinew solve`'s options.
const std::map<std::string, Setter<ShotSolveOptions>>& SolveKeywords() {
  using O = ShotSolveOptions;
  static const std::map<std::string, Setter<O>> table = {
      {"markers", [](O* o, const py::handle& v) { o->markers_file = v.cast<std::string>(); }},
      {"jaw_keys", [](O* o, const py::handle& v) { o->jaw_keys_file = v.cast<std::string>(); }},
      {"write_meshes", [](O* o, const py::handle& v) { o->write_meshes = v.cast<bool>(); }},
      {"window_index", [](O* o, const py::handle& v) { o->window_indices = v.cast<std::vector<int>>(); }},
      {"baseline", [](O* o, const py::handle& v) { o->baseline = v.cast<std::string>(); }},
      {"threads", [](O* o, const py::handle& v) { o->solve.threads = v.cast<int>(); }},
      {"window", [](O* o, const py::handle& v) { o->solve.window.length = v.cast<int>(); }},
      {"overlap", [](O* o, const py::handle& v) { o->solve.window.overlap = v.cast<int>(); }},
      {"marker_filter", [](O* o, const py::handle& v) { o->solve.marker_filter.half_width_frames = v.cast<double>(); }},
      {"marker_filter_max", [](O* o, const py::handle& v) { o->solve.marker_filter.max_half_width_frames = v.cast<int>(); }},
      {"marker_filter_fixed", [](O* o, const py::handle& v) { o->solve.marker_filter.adaptive_width = !v.cast<bool>(); }},
      {"marker_filter_alone", [](O* o, const py::handle& v) { o->solve.marker_filter.coherent_robustness = !v.cast<bool>(); }},
      {"fill_gaps", [](O* o, const py::handle& v) { o->solve.marker_filter.fill_gaps_frames = v.cast<double>(); }},
      {"solve_vertices", [](O* o, const py::handle& v) { o->solve.max_solve_vertices = v.cast<int>(); }},
      {"ae_weight", [](O* o, const py::handle& v) { o->solve.strain.autoencoder_weight = v.cast<double>(); }},
      {"strain_bound_margin", [](O* o, const py::handle& v) { o->solve.strain.bound_margin = v.cast<double>(); }},
      {"strain_smoothness", [](O* o, const py::handle& v) { o->solve.strain.smoothness_weight = v.cast<double>(); }},
      {"strain_smoothness_noise",
       [](O* o, const py::handle& v) { o->solve.strain.smoothness_noise_mm = v.cast<double>(); }},
      {"strain_ridge", [](O* o, const py::handle& v) { o->solve.strain.ridge_weight = v.cast<double>(); }},
      {"strain_iterations", [](O* o, const py::handle& v) { o->solve.strain.max_iterations = v.cast<int>(); }},
      {"no_window_prior", [](O* o, const py::handle& v) { o->solve.strain.window_prior = !v.cast<bool>(); }},
      {"window_prior", [](O* o, const py::handle& v) { o->solve.strain.window_prior_weight = v.cast<double>(); }},
      {"window_prior_min_noise",
       [](O* o, const py::handle& v) { o->solve.strain.window_prior_min_noise_mm = v.cast<double>(); }},
      {"window_prior_floor", [](O* o, const py::handle& v) { o->solve.strain.window_prior_floor = v.cast<double>(); }},
      {"window_prior_iterations",
       [](O* o, const py::handle& v) { o->solve.strain.window_prior_iterations = v.cast<int>(); }},
      {"pose_only", [](O* o, const py::handle& v) { o->solve.solve_strains = !v.cast<bool>(); }},
      {"jaw_acceleration", [](O* o, const py::handle& v) { o->solve.pose.jaw_acceleration_weight = v.cast<double>(); }},
      {"jaw_protrusion_acceleration",
       [](O* o, const py::handle& v) { o->solve.pose.jaw_protrusion_acceleration_weight = v.cast<double>(); }},
      {"eye_acceleration", [](O* o, const py::handle& v) { o->solve.pose.eye_acceleration_weight = v.cast<double>(); }},
      {"jaw_prior", [](O* o, const py::handle& v) { o->solve.pose.jaw_prior_weight = v.cast<double>(); }},
      {"eye_prior", [](O* o, const py::handle& v) { o->solve.pose.eye_prior_weight = v.cast<double>(); }},
      {"pose_target_weight", [](O* o, const py::handle& v) { o->solve.pose.target_weight = v.cast<double>(); }},
      {"strain_target_weight", [](O* o, const py::handle& v) { o->solve.strain.target_weight = v.cast<double>(); }},
      {"strain_marker_weight", [](O* o, const py::handle& v) { o->solve.strain.marker_weight = v.cast<double>(); }},
      {"alternations", [](O* o, const py::handle& v) { o->solve.alternations = v.cast<int>(); }},
      {"pupil_weight", [](O* o, const py::handle& v) { o->solve.pose.pupil_weight = v.cast<double>(); }},
      {"teeth_weight", [](O* o, const py::handle& v) { o->solve.pose.teeth_weight = v.cast<double>(); }},
      {"pose_iterations", [](O* o, const py::handle& v) { o->solve.pose.max_iterations = v.cast<int>(); }},
      {"resume", [](O* o, const py::handle& v) { o->solve.resume = v.cast<bool>(); }},
      {"blend", [](O* o, const py::handle& v) { o->solve.blend_only = v.cast<bool>(); }},
  };
  return table;
}

// Keyword → field of FitMeshOptions; the names of `sinew fit-mesh`'s options.
const std::map<std::string, Setter<FitMeshOptions>>& FitKeywords() {
  using O = FitMeshOptions;
  static const std::map<std::string, Setter<O>> table = {
      {"fit_vertices", [](O* o, const py::handle& v) { o->max_fit_vertices = v.cast<int>(); }},
      {"pose_vertices", [](O* o, const py::handle& v) { o->max_pose_vertices = v.cast<int>(); }},
      {"alternations", [](O* o, const py::handle& v) { o->alternations = v.cast<int>(); }},
      {"ae_weight", [](O* o, const py::handle& v) { o->strain.autoencoder_weight = v.cast<double>(); }},
      {"strain_bound_margin", [](O* o, const py::handle& v) { o->strain.bound_margin = v.cast<double>(); }},
      {"strain_iterations", [](O* o, const py::handle& v) { o->strain.max_iterations = v.cast<int>(); }},
      {"threads", [](O* o, const py::handle& v) { o->threads = v.cast<int>(); }},
  };
  return table;
}

// ---- Puppet ----
PoseParameters ThetaFrom(const Eigen::VectorXd& theta) {
  if (theta.size() != kNumPoseParameters)
    SINEW_THROW_INPUT() << "theta: expected " << kNumPoseParameters
                        << " values (jaw open, lateral, protrusion, eye_left yaw, pitch, eye_right yaw, pitch), got "
                        << theta.size();
  if (!theta.allFinite()) SINEW_THROW_INPUT() << "theta: values must be finite";
  return theta;
}

void CheckGamma(const Puppet& puppet, const Eigen::VectorXd& gamma) {
  if (gamma.size() != puppet.num_strains())
    SINEW_THROW_INPUT() << "gamma: expected " << puppet.num_strains() << " strains (the puppet's muscles), got "
                        << gamma.size();
  if (!gamma.allFinite()) SINEW_THROW_INPUT() << "gamma: values must be finite";
}

// M(θ, γ) for one frame (theta 7, gamma S) → N x 3, or for F frames (F x 7, F x S) → F x N x 3.
py::array Evaluate(const Puppet& puppet, const py::array_t<double>& theta, const py::array_t<double>& gamma) {
  if (theta.ndim() == 1) {
    const Eigen::VectorXd t = theta.cast<Eigen::VectorXd>(), g = gamma.cast<Eigen::VectorXd>();
    const PoseParameters th = ThetaFrom(t);
    CheckGamma(puppet, g);
    RowMatrixX3d v;
    {
      py::gil_scoped_release release;
      v = puppet.EvaluateMesh(th, g);
    }
    return py::cast(std::move(v));
  }
  const RowMatrixXd t = theta.cast<RowMatrixXd>(), g = gamma.cast<RowMatrixXd>();
  if (t.rows() != g.rows())
    SINEW_THROW_INPUT() << "evaluate: theta has " << t.rows() << " frames, gamma " << g.rows();
  const int F = int(t.rows()), N = puppet.num_vertices();
  std::vector<PoseParameters> thetas;
  for (int f = 0; f < F; ++f) thetas.push_back(ThetaFrom(t.row(f).transpose()));
  for (int f = 0; f < F; ++f) CheckGamma(puppet, g.row(f).transpose());
  std::vector<double> out(size_t(F) * N * 3);
  {
    py::gil_scoped_release release;
    for (int f = 0; f < F; ++f) {
      Eigen::Map<RowMatrixX3d>(out.data() + size_t(f) * N * 3, N, 3) =
          puppet.EvaluateMesh(thetas[f], g.row(f).transpose());
    }
  }
  return ToArray(std::move(out), {F, N, 3});
}

// A fitter: the puppet's FitMeshModel, built once, fitting many meshes (sinew fit-mesh).
struct MeshFitter {
  std::shared_ptr<const Puppet> puppet;
  FitMeshOptions options;
  FitMeshModel model;
};

py::dict FitResultDict(const MeshFitter& fitter, const FitMeshResult& r, const MeshError& error) {
  py::dict d = ToPython(FitMeshToJson(*fitter.puppet, fitter.model, r, error));
  d["theta"] = py::cast(Eigen::VectorXd(r.theta));
  d["gamma"] = py::cast(r.gamma);
  return d;
}

py::dict Fit(const MeshFitter& fitter, const Eigen::MatrixX3d& vertices, const py::object& start) {
  FitMeshStart s;
  const bool warm = !start.is_none();
  if (warm) {
    if (py::isinstance<py::str>(start)) {
      s = ReadFitMeshStart(start.cast<std::string>(), *fitter.puppet);
    } else {
      const py::dict d = start.cast<py::dict>();
      if (!d.contains("theta") || !d.contains("gamma"))
        SINEW_THROW_INPUT() << "start: expected a fit result (a dict with theta and gamma) or a sinew.fit file";
      s.theta = ThetaFrom(d["theta"].cast<Eigen::VectorXd>());
      s.gamma = d["gamma"].cast<Eigen::VectorXd>();
    }
  }
  FitMeshResult r;
  MeshError error;
  {
    py::gil_scoped_release release;
    r = FitMesh(fitter.model, vertices, fitter.options, warm ? &s : nullptr);
    error = FaceMaskError(*fitter.puppet, r.theta, r.gamma, vertices);
  }
  return FitResultDict(fitter, r, error);
}

std::shared_ptr<MeshFitter> MakeFitter(std::shared_ptr<const Puppet> puppet, const py::kwargs& kwargs) {
  auto f = std::make_shared<MeshFitter>();
  f->puppet = std::move(puppet);
  ApplyKeywords("fit_mesh", FitKeywords(), kwargs, &f->options);
  f->options.Check();
  py::gil_scoped_release release;
  f->model = MakeFitMeshModel(*f->puppet, f->options);
  return f;
}

// ---- Tracks: Tracks3d xyz (F x 3M) ↔ F x M x 3 with NaN where a sample is missing. ----
py::array Tracks3dPositions(const Tracks3d& t) {
  const int F = t.num_frames(), M = t.num_markers();
  std::vector<double> out(size_t(F) * M * 3, kNaN);
  for (int f = 0; f < F; ++f)
    for (int m = 0; m < M; ++m)
      if (t.Valid(f, m))
        for (int k = 0; k < 3; ++k) out[(size_t(f) * M + m) * 3 + k] = t.xyz(f, 3 * m + k);
  return ToArray(std::move(out), {F, M, 3});
}

Tracks3d MakeTracks3d(const std::vector<std::string>& markers,
                      const py::array_t<double>& positions,
                      double fps,
                      int first_frame,
                      const py::object& residual) {
  const auto p = positions.unchecked();
  if (p.ndim() != 3 || p.shape(1) != py::ssize_t(markers.size()) || p.shape(2) != 3)
    SINEW_THROW_INPUT() << "positions: expected frames x " << markers.size() << " markers x 3, got " << p.ndim()
                        << " dimensions";
  Tracks3d t;
  t.fps = fps;
  t.first_frame = first_frame;
  t.Resize(int(p.shape(0)), markers);
  Eigen::MatrixXd res;
  if (!residual.is_none()) {
    res = residual.cast<Eigen::MatrixXd>();
    if (res.rows() != p.shape(0) || res.cols() != p.shape(1))
      SINEW_THROW_INPUT() << "residual: expected frames x markers (" << p.shape(0) << " x " << p.shape(1) << ")";
  }
  for (int f = 0; f < t.num_frames(); ++f) {
    for (int m = 0; m < t.num_markers(); ++m) {
      const Eigen::Vector3d x(p(f, m, 0), p(f, m, 1), p(f, m, 2));
      if (!x.allFinite()) continue;
      t.Set(f, m, x, res.size() ? res(f, m) : 0.0);
    }
  }
  return t;
}

Curves ReadCurves(const std::string& path, double fps) {
  const std::string ext = path.size() >= 4 ? path.substr(path.rfind('.') + 1) : "";
  if (ext == "json") return ReadCurvesJson(path);
  if (ext == "csv") return ReadCurvesCsv(path, fps);
  if (ext == "anim") return ReadCurvesAnim(path);
  SINEW_THROW_INPUT() << path << ": unknown curves format (expected .json, .csv or .anim)";
}

void WriteCurves(const std::string& path, const Curves& curves) {
  curves.Check();
  const std::string ext = path.substr(path.rfind('.') + 1);
  if (ext == "json") return WriteCurvesJson(path, curves);
  if (ext == "csv") return WriteCurvesCsv(path, curves);
  if (ext == "anim") return WriteCurvesAnim(path, curves);
  SINEW_THROW_INPUT() << path << ": unknown curves format (expected .json, .csv or .anim)";
}

}  // namespace
}  // namespace sinew

PYBIND11_MODULE(sinew, m) {
  using namespace sinew;
  m.doc() =
      "sinew: facial performance capture onto an anatomically parameterised face.\n\n"
      "Thin bindings over the libraries the `sinew` command line runs: the puppet M(theta, gamma),\n"
      "fit-mesh, the shot solve, and readers and writers for tracks, cameras, curves and meshes.\n"
      "Lengths in millimetres, angles in radians. Errors the CLI reports raise sinew.InputError\n"
      "(a ValueError) with the same message. docs/python.md.";
  m.attr("__version__") = SINEW_VERSION;
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    }
  });

  m.def(
      "set_log_level", [](const std::string& level) { SetLogLevel(LogLevelFromString(level)); }, py::arg("level"),
      "Log level of sinew's messages on stderr: debug, info, warning, error or silent.");
  m.def(
      "set_progress", [](bool enabled) { Progress::SetEnabled(enabled); }, py::arg("enabled"),
      "Progress lines on stderr for long calls (solve); on by default, as in the CLI.");

  // ---- Puppet ----
  py::class_<Puppet, std::shared_ptr<Puppet>>(m, "Puppet",
                                               "A trained face model M(theta, gamma) (sinew train's output).")
      .def_static(
          "load",
          [](const std::string& dir) {
            py::gil_scoped_release release;
            return std::make_shared<Puppet>(ReadPuppet(dir));
          },
          py::arg("path"), "Reads and validates a puppet directory (puppet.json and its NPY arrays).")
      .def_readonly("name", &Puppet::name)
      .def_property_readonly("num_vertices", &Puppet::num_vertices)
      .def_property_readonly("num_strains", &Puppet::num_strains)
      .def_property_readonly_static("num_pose_parameters", [](py::object) { return kNumPoseParameters; })
      .def_property_readonly(
          "muscles",
          [](const Puppet& p) {
            std::vector<std::string> names;
            for (const PuppetMuscle& mu : p.muscles) names.push_back(mu.name);
            return names;
          },
          "Muscle names in strain order (gamma's order).")
      .def_property_readonly(
          "jaw_controls",
          [](const Puppet& p) {
            std::vector<std::string> names;
            for (const ControlRange& c : p.jaw_controls) names.push_back(c.name);
            return names;
          },
          "Jaw control names (theta[0:3]).")
      .def_property_readonly("channels", &SolveChannels,
                             "Curve channels of a solve in values order: strains, jaw controls, eye angles.")
      .def_property_readonly(
          "neutral", [](const Puppet& p) { return RowMatrixX3d(p.neutral); }, "Neutral skin T, N x 3 (mm).")
      .def_property_readonly(
          "faces", [](const Puppet& p) { return Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>(p.faces); },
          "Skin triangles, #F x 3 vertex ids.")
      .def_property_readonly("face_mask", [](const Puppet& p) { return p.face_mask; })
      .def_property_readonly(
          "rest_theta",
          [](const Puppet& p) {
            return Eigen::VectorXd(MakePoseParameters(p.rest_jaw_controls, Eigen::Vector2d::Zero(),
                                                      Eigen::Vector2d::Zero()));
          },
          "The rest pose theta* (M(theta*, 0) is the neutral).")
      .def_readonly("content_hash", &Puppet::content_hash)
      .def("evaluate", &Evaluate, py::arg("theta"), py::arg("gamma"),
           "M(theta, gamma): theta (7: jaw open, lateral, protrusion, eye_left yaw, pitch, eye_right yaw,\n"
           "pitch; rad) and gamma (S strains) -> skin vertices N x 3 (mm, head space); or F x 7 and\n"
           "F x S -> F x N x 3.")
      .def(
          "theta_gamma",
          [](const Puppet& p, const Curves& curves, int frame) {
            const std::vector<std::string> channels = SolveChannels(p);
            const int row = frame - curves.first_frame;
            if (row < 0 || row >= curves.num_frames())
              SINEW_THROW_INPUT() << "frame " << frame << ": the curves hold frames " << curves.first_frame << ".."
                                  << curves.last_frame();
            Eigen::VectorXd v(channels.size());
            for (size_t c = 0; c < channels.size(); ++c) {
              const int col = curves.ChannelIndex(channels[c]);
              if (col < 0) SINEW_THROW_INPUT() << "curves: lack channel " << channels[c] << " of the puppet";
              v[c] = curves.values(row, col);
            }
            const int S = p.num_strains();
            return py::make_tuple(Eigen::VectorXd(v.segment(S, kNumPoseParameters)), Eigen::VectorXd(v.head(S)));
          },
          py::arg("curves"), py::arg("frame"),
          "(theta, gamma) of a frame number of solved curves, for evaluate().")
      .def("__repr__", [](const Puppet& p) {
        return "<sinew.Puppet '" + p.name + "': " + std::to_string(p.num_vertices()) + " vertices, " +
               std::to_string(p.num_strains()) + " strains>";
      });

  py::class_<MeshFitter, std::shared_ptr<MeshFitter>>(
      m, "MeshFitter",
      "fit-mesh's model of a puppet, built once: fit() many target meshes (warm starts for edits).")
      .def(py::init([](std::shared_ptr<Puppet> puppet, const py::kwargs& kw) { return MakeFitter(puppet, kw); }),
           py::arg("puppet"),
           "Options as sinew fit-mesh's: fit_vertices, pose_vertices, alternations, ae_weight,\n"
           "strain_bound_margin, strain_iterations, threads.")
      .def("fit", &Fit, py::arg("vertices"), py::arg("start") = py::none(),
           "Fits theta and gamma to a target mesh (N x 3, head space, mm). start: a previous result or a\n"
           "sinew.fit file. Returns the sinew.fit document as a dict, with theta and gamma as arrays.");
  m.def(
      "fit_mesh",
      [](std::shared_ptr<Puppet> puppet, const Eigen::MatrixX3d& vertices, const py::object& start,
         const py::kwargs& kw) { return Fit(*MakeFitter(puppet, kw), vertices, start); },
      py::arg("puppet"), py::arg("vertices"), py::arg("start") = py::none(),
      "One fit-mesh (MeshFitter(puppet, **options).fit(vertices, start)).");

  m.def(
      "solve",
      [](const std::string& puppet, const std::string& shot, const std::string& out, const py::kwargs& kw) {
        ShotSolveOptions o;
        o.puppet_dir = puppet;
        o.shot_dir = shot;
        o.out_dir = out;
        ApplyKeywords("solve", SolveKeywords(), kw, &o);
        ShotSolveOutcome r;
        {
          py::gil_scoped_release release;
          r = SolveShot(o);
        }
        if (!r.complete) {
          py::dict d;
          d["complete"] = false;
          d["solved_windows"] = r.solved_windows;
          d["windows_dir"] = r.windows_dir;
          return py::object(d);
        }
        return ToPython(r.report);
      },
      py::arg("puppet"), py::arg("shot"), py::arg("out"),
      "sinew solve: solves a shot's head-space markers onto a puppet and writes curves.json, .csv,\n"
      ".anim, solve_report.json (and meshes.npy with write_meshes=True) into out. Options are sinew\n"
      "solve's, '-' written '_' (window=240, ae_weight=0.01, pose_only=True, markers=PATH, ...).\n"
      "Returns solve_report.json as a dict.");

  // ---- Tracks ----
  py::class_<Tracks3d>(m, "Tracks3d", "3D marker tracks (mm): frames x markers, NaN where missing.")
      .def(py::init(&MakeTracks3d), py::arg("markers"), py::arg("positions"), py::arg("fps") = 60.0,
           py::arg("first_frame") = 0, py::arg("residual") = py::none(),
           "positions: F x M x 3 (NaN: missing); residual: F x M (optional).")
      .def_readwrite("fps", &Tracks3d::fps)
      .def_readwrite("first_frame", &Tracks3d::first_frame)
      .def_readonly("markers", &Tracks3d::markers, "Marker labels.")
      .def_property_readonly("positions", &Tracks3dPositions, "F x M x 3 (mm), NaN where missing.")
      .def_property_readonly(
          "residual", [](const Tracks3d& t) { return RowMatrixXd(t.residual); }, "F x M; < 0 where missing.")
      .def_property_readonly("num_frames", &Tracks3d::num_frames)
      .def_property_readonly("num_markers", &Tracks3d::num_markers);
  m.def(
      "read_tracks3d", [](const std::string& path, double fps) { return ReadTracks3d(path, fps); },
      py::arg("path"), py::arg("fps") = 60.0,
      "Reads .c3d, .trc, .csv or .json 3D tracks (C3D/TRC units converted to mm; fps for CSV).");
  m.def("write_tracks3d", &WriteTracks3d, py::arg("path"), py::arg("tracks"),
        "Writes .c3d, .trc, .csv or .json by extension.");

  py::class_<Tracks2d>(m, "Tracks2d", "2D tracks of one camera (px): frames x markers, NaN where missing.")
      .def_readonly("camera", &Tracks2d::camera)
      .def_readwrite("fps", &Tracks2d::fps)
      .def_readwrite("first_frame", &Tracks2d::first_frame)
      .def_readonly("markers", &Tracks2d::markers)
      .def_property_readonly(
          "positions",
          [](const Tracks2d& t) {
            const int F = t.num_frames(), M = t.num_markers();
            std::vector<double> out(size_t(F) * M * 2, kNaN);
            for (int f = 0; f < F; ++f)
              for (int k = 0; k < M; ++k)
                if (t.Valid(f, k)) {
                  out[(size_t(f) * M + k) * 2] = t.x_px(f, k);
                  out[(size_t(f) * M + k) * 2 + 1] = t.y_px(f, k);
                }
            return ToArray(std::move(out), {F, M, 2});
          },
          "F x M x 2 pixels, NaN where missing.")
      .def_property_readonly("weight", [](const Tracks2d& t) { return RowMatrixXd(t.weight); });
  m.def(
      "read_tracks2d",
      [](const std::string& path, const std::string& camera, double fps) { return ReadTracks2dCsv(path, camera, fps); },
      py::arg("path"), py::arg("camera"), py::arg("fps") = 60.0,
      "Reads a tracks2d CSV (frame,marker,x_px,y_px[,weight]).");
  m.def("write_tracks2d", &WriteTracks2dCsv, py::arg("path"), py::arg("tracks"));

  // ---- Cameras ----
  py::class_<Camera>(m, "Camera", "A calibrated camera (OpenCV convention; cam_from_rig in mm).")
      .def(py::init<>())
      .def_readwrite("name", &Camera::name)
      .def_property(
          "model", [](const Camera& c) { return ToString(c.model); },
          [](Camera& c, const std::string& s) { c.model = CameraModelFromString(s); })
      .def_readwrite("width", &Camera::width)
      .def_readwrite("height", &Camera::height)
      .def_readwrite("fx", &Camera::fx)
      .def_readwrite("fy", &Camera::fy)
      .def_readwrite("cx", &Camera::cx)
      .def_readwrite("cy", &Camera::cy)
      .def_readwrite("distortion", &Camera::distortion)
      .def_property(
          "rotation", [](const Camera& c) { return Eigen::Matrix3d(c.cam_from_rig.rotation); },
          [](Camera& c, const Eigen::Matrix3d& r) { c.cam_from_rig.rotation = r; }, "cam_from_rig rotation (3 x 3).")
      .def_property(
          "translation", [](const Camera& c) { return Eigen::Vector3d(c.cam_from_rig.translation); },
          [](Camera& c, const Eigen::Vector3d& t) { c.cam_from_rig.translation = t; }, "cam_from_rig translation (mm).")
      .def("K", &Camera::K, "The 3 x 3 calibration matrix.")
      .def(
          "project",
          [](const Camera& c, const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& points) {
            Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> px(points.rows(), 2);
            for (int i = 0; i < points.rows(); ++i) {
              Eigen::Vector2d p;
              if (c.Project(points.row(i).transpose(), &p)) px.row(i) = p.transpose();
              else px.row(i).setConstant(kNaN);
            }
            return px;
          },
          py::arg("points_in_rig"),
          "Rig-space points (n x 3, mm) -> pixels (n x 2), distortion included; NaN behind the camera.")
      .def("check", &Camera::Check, "Raises InputError naming the bad field.")
      .def("__repr__", [](const Camera& c) {
        return "<sinew.Camera '" + c.name + "' " + ToString(c.model) + " " + std::to_string(c.width) + "x" +
               std::to_string(c.height) + ">";
      });
  m.def(
      "read_calibration", [](const std::string& path) { return ReadCalibration(path).cameras; }, py::arg("path"),
      "Reads calibration.json (sinew.calibration) -> list of Camera.");
  m.def(
      "write_calibration",
      [](const std::string& path, const std::vector<Camera>& cameras) {
        Calibration c;
        c.cameras = cameras;
        c.Check();
        WriteCalibration(path, c);
      },
      py::arg("path"), py::arg("cameras"));

  // ---- Curves ----
  py::class_<Curves>(m, "Curves", "Animation curves: values frames x channels (strain/..., jaw/..., eye_*/...).")
      .def(py::init([](const std::vector<std::string>& channels, const Eigen::MatrixXd& values, double fps,
                       int first_frame) {
             Curves c;
             c.channels = channels;
             c.values = values;
             c.fps = fps;
             c.first_frame = first_frame;
             c.Check();
             return c;
           }),
           py::arg("channels"), py::arg("values"), py::arg("fps") = 60.0, py::arg("first_frame") = 0)
      .def_readwrite("fps", &Curves::fps)
      .def_readwrite("first_frame", &Curves::first_frame)
      .def_readonly("channels", &Curves::channels)
      .def_property_readonly("values", [](const Curves& c) { return RowMatrixXd(c.values); }, "F x C.")
      .def_property_readonly("provenance", [](const Curves& c) { return ToPython(c.provenance); })
      .def_property_readonly("num_frames", &Curves::num_frames)
      .def("channel", [](const Curves& c, const std::string& name) {
        const int k = c.ChannelIndex(name);
        if (k < 0) SINEW_THROW_INPUT() << "curves: no channel " << name;
        return Eigen::VectorXd(c.values.col(k));
      }, py::arg("name"), "One channel's values (F).");
  m.def("read_curves", &ReadCurves, py::arg("path"), py::arg("fps") = 60.0,
        "Reads curves.json, .csv (at fps) or Maya .anim by extension.");
  m.def("write_curves", &WriteCurves, py::arg("path"), py::arg("curves"),
        "Writes curves.json, .csv or Maya .anim by extension.");

  // ---- Meshes ----
  m.def(
      "read_mesh",
      [](const std::string& path) {
        const TriMesh mesh = ReadMesh(path);
        return py::make_tuple(RowMatrixX3d(mesh.vertices),
                              Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>(mesh.faces));
      },
      py::arg("path"), "Reads OBJ or PLY -> (vertices N x 3, faces #F x 3).");
  m.def(
      "write_mesh",
      [](const std::string& path, const Eigen::MatrixX3d& vertices, const FaceMatrix& faces) {
        TriMesh mesh{vertices, faces};
        ValidateMesh(mesh, path);
        WriteMesh(path, mesh);
      },
      py::arg("path"), py::arg("vertices"), py::arg("faces"), "Writes OBJ or PLY by extension.");
}
