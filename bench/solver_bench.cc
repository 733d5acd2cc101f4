// Solver benchmarks (DESIGN §8, paper §8.1.2).
//
//   solver_bench accuracy  [--out DIR] [--scale demo|small] [--face template|B|ict] [--ict DIR]
//                          [--person N] [--dataset-frames N] [--threads N] [--target-noise MM]
//                          [--reuse] [--floors-only | --no-floors] [--variants 3d,2d,outliers,drop20]
//                          [--facs both|posed|none] [--set name=value ...]
//   solver_bench tune-facs [--out DIR] [--scale demo|small] [--threads N] [--reuse]
//   solver_bench speed     [--out DIR] [--scale paper|demo|small] [--threads N] [--reuse]
//
// accuracy: synthesises an actor (synth/, as `sinew demo`), trains the puppet (cached in
// DIR/puppet; --reuse skips synthesis and training when it is there), synthesises three held-out
// shots (other seeds, so other mixes of speech, emotions and actions; 340 markers) and solves each
// with sinew (Solve, default SolveOptions), the FACS baseline (default FacsBaselineOptions) and
// reports the pseudo-inverse targets alone, on these marker sets (--dataset-frames: the actor's
// training frames instead of the scale's 2,400 or 600, for how the ratio depends on the data):
//   3d        truth/markers3d in head space + 0.2 mm Gaussian noise, 3 % dropouts
//   2d        triangulated from the shot's 2D tracks (0.2 px noise, 3 % dropouts) and stabilised
//   outliers  3d + 5 % outliers (displaced 2–10 mm in a random direction) + 1 % label swaps
//             (a marker takes its nearest neighbour's position)
//   drop20    truth + 0.2 mm noise, 20 % dropouts
// The FACS baseline runs twice, both rigs of 200 head-space deltas V − T of training meshes: frames
// chosen by farthest-point sampling of the posed deltas ("FACS"), and the puppet's own shapes,
// chosen on the unposed deltas W⁻¹(V) − T as DESIGN §5.9 says ("FACS, puppet's shapes": what
// `sinew solve --baseline facs` runs); the ratio is against the better of the two on each row.
// The rig's floor per shot (RigFloor): every truth frame at its true pose with any strain
// displacement (linear least squares on the face mask), more freedom than any solve has. The
// markers' floors (MarkerFloors): the same, fitted to the truth's marker positions only, exact
// and at 0.2 mm noise (MAP under the strain prior, frame by frame and jointly in time): what any
// estimator through this rig with a Gaussian prior reads from these markers knowing the pose.
// --floors-only / --no-floors: the floors alone, or the solves alone; --variants: these marker
// sets only; --facs: which FACS rigs to solve; --set: solve options for experiments (ApplySet).
// Environment: SINEW_BENCH_FILTER_STATS prints the marker filter's outcome per solve;
// SINEW_BENCH_POSE_FLOOR the markers' floors at sinew's solved poses (3D and exact rows), the pose
// error per control and the poses (DIR/pose_SHOT.csv: truth θ, then sinew's); SINEW_BENCH_TRUE_JAW
// holds every frame's jaw at the truth's (jaw keys). --variants exact: markers without noise.
// Table: mean (max) vertex error, mm, face mask; written to DIR/accuracy.{json,md}.
// --face B (issue 7): the actor is a second face that is not the template (`synth actor --variant
// B`: other proportions, a random triangulation, at the scale's vertex count), delivered as a
// studio would (`synth export-obj`, centimetres) and brought in by `actor import` and `dataset
// import` (the template's curves and markers transferred through the landmarks, canonical jaw
// controls derived from the jaw transforms); the held-out shots are the generator's, painted with
// the imported marker layout. The floor's true poses are the generator's jaw transforms in the
// imported actor's canonical controls (about its own pivot).
//
// speed: the paper-scale solve (DESIGN §8: 85,000 vertices, 178 strains, 340 markers, a 1,000-frame
// shot; --scale paper, the default for this mode): actor and puppet as for accuracy (training a
// paper-scale puppet takes about 15 minutes; --reuse keeps it), one held-out shot with 3D markers
// (0.2 mm noise, 3 % dropouts), solved with default SolveOptions. Reports the puppet load, each
// stage (pseudo-inverse; pose and strain steps summed over windows, in thread-seconds, since
// windows run in parallel), the whole solve in frames per second, the mean vertex error and the
// peak resident memory; written to DIR/speed.{json,md}.
//
// tune-facs: chooses α (ridge) and λ (smoothness) of the FACS baseline on the training dataset's
// held-out clips (markers from the dataset meshes, 0.2 mm noise, 3 % dropouts), never on the
// benchmark shots; writes DIR/tune_facs.{json,md}.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "bench/bench_markers.h"
#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/shot_triangulation.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/npy.h"
#include "core/parallel.h"
#include "core/random.h"
#include "model/actor.h"
#include "model/actor_import.h"
#include "model/dataset.h"
#include "model/dataset_import.h"
#include "model/puppet.h"
#include "model/training.h"
#include "solver/evaluation.h"
#include "solver/facs_baseline.h"
#include "solver/solve.h"
#include "synth/face_surface.h"
#include "synth/ict_world.h"
#include "synth/obj_export.h"
#include "synth/synth_actor.h"
#include "synth/synth_shot.h"

namespace sinew {
namespace {

struct Args {
  std::string mode;
  std::string out = "solver_bench_out";
  std::string scale;  // default: small, or paper for speed
  std::string face = "template";  // or B: a second face, imported; ict: the real-face world (accuracy)
  std::string ict_dir;            // --face ict: the ICT-FaceKit folder
  uint64_t person = 1;            // --face ict: the person's seed
  int threads = 0;
  int dataset_frames = 0;  // 0: the scale's
  // accuracy: the targets' σ_n fixed at this (mm), as `sinew solve --target-noise`; 0: from the
  // markers (the default)
  double target_noise_mm = 0;
  bool reuse = false;
  bool floors_only = false;  // accuracy --floors-only: the floors, no solves
  bool floors = true;        // accuracy --no-floors: the solves only
  std::string variants;      // accuracy --variants 3d,outliers,...: these marker sets only
  std::string facs = "both";  // accuracy --facs both|posed|none: which FACS rigs to solve
  // accuracy and speed --set name=value: solve options (both solvers where they share one), see ApplySet
  std::vector<std::pair<std::string, double>> sets;
};

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

int Usage() {
  std::fprintf(
      stderr,
      "usage: solver_bench accuracy|tune-facs|speed [--out DIR] [--scale paper|demo|small] "
      "[--face template|B|ict] [--ict DIR] [--person N] [--dataset-frames N] [--threads N] [--target-noise MM] [--reuse]\n"
      "       [--floors-only|--no-floors] [--variants LIST] [--facs both|posed|none] [--set name=value]\n");
  return 2;
}

struct Scale {
  int vertices, dataset_frames, shot_frames;
};
Scale ScaleOf(const std::string& s) {
  if (s == "paper") return Scale{85000, 7000, 1000};
  return s == "demo" ? Scale{12000, 2400, 300} : Scale{3000, 600, 120};
}

double PeakMemoryGb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / (1024.0 * 1024.0);  // ru_maxrss is in KiB on Linux
}

bool Imported(const Args& a) { return a.face != "template"; }
bool Ict(const Args& a) { return a.face == "ict"; }
// The generator's actor (`synth actor --out`), and the actor and dataset the puppet is trained on:
// the generator's own, or (--face B) those `actor import` and `dataset import` built.
std::string SynthDir(const Args& a) { return JoinPath(a.out, "data"); }
std::string ActorDir(const Args& a) {
  return JoinPath(a.out, Imported(a) ? "import/actor" : "data/actor");
}
std::string DatasetDir(const Args& a) {
  return JoinPath(a.out, Imported(a) ? "import/dataset" : "data/dataset");
}

// Synthesises a held-out shot (and triangulates its generator tracks) unless --reuse finds it.
void PrepareShot(const Args& a, const Actor& actor, const Eigen::MatrixX3d& neutral_markers,
                 const std::string& shot_dir, uint64_t seed, int frames) {
  if (a.reuse && FileExists(JoinPath(shot_dir, "shot.json"))) return;
  synth::SynthShotOptions s;
  s.actor_dir = SynthDir(a);
  if (Imported(a)) s.markers_file = JoinPath(ActorDir(a), "markers.json");
  s.out_dir = shot_dir;
  s.frames = frames;
  s.seed = seed;
  s.noise_px = 0.2;
  s.dropout = 0.03;
  s.threads = a.threads;
  std::fprintf(stderr, "solver_bench: synthesise %s (seed %llu, %d frames)\n", shot_dir.c_str(),
               (unsigned long long)seed, frames);
  synth::RunSynthShot(s);
  ShotTriangulationOptions tri;
  tri.triangulation.threads = a.threads;
  tri.stabilization.threads = a.threads;
  TriangulateShot(tri, shot_dir, actor.markers, neutral_markers);
}

void PrepareIctActor(const Args& a);
void PrepareSynthActor(const Args& a, const Scale& sc);

// Actor, dataset and puppet in DIR (synthesised and trained unless --reuse finds them).
void PrepareActor(const Args& a) {
  const std::string puppet_dir = JoinPath(a.out, "puppet");
  if (a.reuse && FileExists(JoinPath(puppet_dir, "puppet.json"))) {
    std::fprintf(stderr, "solver_bench: reusing %s\n", puppet_dir.c_str());
    return;
  }
  const Scale sc = ScaleOf(a.scale);
  if (Ict(a)) {
    PrepareIctActor(a);
  } else {
    PrepareSynthActor(a, sc);
  }
  TrainOptions t;
  t.actor_dir = ActorDir(a);
  t.dataset_dir = DatasetDir(a);
  t.out_dir = puppet_dir;
  t.num_threads = a.threads;
  std::fprintf(stderr, "solver_bench: train the puppet\n");
  const auto t0 = std::chrono::steady_clock::now();
  RunTrain(t);
  std::fprintf(stderr, "solver_bench: trained in %.1f s\n", Since(t0));
}

// The real-face world's delivery, imported as a studio's would be.
void PrepareIctActor(const Args& a) {
  synth::IctActorOptions o;
  o.world.ict_dir = a.ict_dir;
  o.world.person_seed = a.person;
  o.out_dir = SynthDir(a);
  o.frames = a.dataset_frames > 0 ? a.dataset_frames : 3000;
  o.threads = a.threads;
  std::fprintf(stderr, "solver_bench: the ICT world (person %llu, %d frames)\n", (unsigned long long)a.person,
               o.frames);
  synth::RunIctActor(o);
  const std::string delivery = JoinPath(SynthDir(a), "delivery");
  ActorImportOptions ai;
  ai.mesh_path = JoinPath(delivery, "head.obj");
  ai.head_parts_path = JoinPath(delivery, "head_parts.json");
  ai.landmarks_path = JoinPath(delivery, "landmarks.json");
  ai.jaw_open_path = JoinPath(delivery, "jaw_open.obj");
  ai.out_dir = ActorDir(a);
  ai.units = "cm";
  RunActorImport(ai);
  DatasetImportOptions di;
  di.actor_dir = ActorDir(a);
  di.meshes_pattern = JoinPath(delivery, "clips/*/meshes.npy");
  di.poses_path = JoinPath(delivery, "poses.json");
  di.out_dir = DatasetDir(a);
  di.threads = a.threads;
  RunDatasetImport(di);
}

void PrepareSynthActor(const Args& a, const Scale& sc) {
  synth::SynthActorOptions o;
  o.out_dir = SynthDir(a);
  o.face.vertices = sc.vertices;
  o.frames = a.dataset_frames > 0 ? a.dataset_frames : sc.dataset_frames;
  o.threads = a.threads;
  if (Imported(a)) {
    o.face.vertices = sc.vertices * 4 / 5;  // another resolution as well
    o.face.shape = synth::FaceShapeVariant(a.face);
    o.face.triangulation = 2;  // random, as `synth actor --variant B`
  }
  std::fprintf(stderr, "solver_bench: synthesise the actor (%s face, %d vertices, %d frames)\n",
               a.face.c_str(), o.face.vertices, o.frames);
  synth::RunSynthActor(o);
  if (Imported(a)) {
    // Delivered as plain OBJs in centimetres and imported.
    const std::string delivery = JoinPath(a.out, "import/delivery");
    synth::ObjExportOptions e;
    e.synth_dir = SynthDir(a);
    e.out_dir = delivery;
    e.units = "cm";
    e.threads = a.threads;
    std::fprintf(stderr, "solver_bench: export the face as OBJs (cm) and import it\n");
    synth::RunObjExport(e);
    ActorImportOptions ai;
    ai.neutral_path = JoinPath(delivery, "neutral.obj");
    ai.parts_dir = JoinPath(delivery, "parts");
    ai.landmarks_path = JoinPath(delivery, "landmarks.json");
    ai.out_dir = ActorDir(a);
    ai.units = "cm";
    RunActorImport(ai);
    DatasetImportOptions di;
    di.actor_dir = ActorDir(a);
    di.meshes_pattern = JoinPath(delivery, "clips/*/frame_*.obj");
    di.poses_path = JoinPath(delivery, "poses.json");
    di.out_dir = DatasetDir(a);
    di.units = "cm";
    di.threads = a.threads;
    RunDatasetImport(di);
  }
}

std::vector<std::string> ReportClips(const std::string& puppet_dir, const char* key) {
  const Json r = ReadJson(JoinPath(puppet_dir, "train_report.json"));
  std::vector<std::string> clips;
  if (r.contains(key))
    for (const Json& c : r[key]) clips.push_back(c.get<std::string>());
  return clips;
}

// Posed FACS shapes: farthest-point sampling of V − T over (at most 1,000 strided) training frames,
// as training stage 6 samples its unposed deltas.
Eigen::MatrixXd PosedShapes(const Puppet& puppet, const std::string& dataset_dir,
                            const std::vector<std::string>& train_clips, int K) {
  const DatasetIndex index = ReadDatasetIndex(dataset_dir);
  const int N = puppet.num_vertices();
  long total = 0;
  for (const ClipInfo& c : index.clips)
    if (std::count(train_clips.begin(), train_clips.end(), c.name)) total += c.num_frames;
  const int stride = int(std::max<long>(1, (total + 999) / 1000));
  std::vector<std::vector<float>> frames;
  long g = 0;
  for (const ClipInfo& c : index.clips) {
    if (!std::count(train_clips.begin(), train_clips.end(), c.name)) continue;
    const ClipMeshes m = ReadClipMeshes(JoinPath(ClipDir(dataset_dir, c.name), "meshes.npy"), N);
    for (int f = 0; f < m.num_frames; ++f, ++g) {
      if (g % stride) continue;
      std::vector<float> d(3 * size_t(N));
      for (int v = 0; v < N; ++v)
        for (int k = 0; k < 3; ++k) d[3 * v + k] = float(m.data[(size_t(f) * N + v) * 3 + k] - puppet.neutral(v, k));
      frames.push_back(std::move(d));
    }
  }
  Eigen::MatrixXf D(3 * N, frames.size());
  for (size_t c = 0; c < frames.size(); ++c) D.col(c) = Eigen::Map<const Eigen::VectorXf>(frames[c].data(), 3 * N);
  const std::vector<int> chosen = FarthestPointShapes(D, puppet.face_mask, K);
  Eigen::MatrixXd S(3 * N, chosen.size());
  for (size_t i = 0; i < chosen.size(); ++i) S.col(i) = D.col(chosen[i]).cast<double>();
  std::fprintf(stderr, "solver_bench: %zu posed FACS shapes from %zu training frames\n", chosen.size(), frames.size());
  return S;
}

// Head-space marker positions per frame (F × 3M) → Tracks3d with noise, dropouts, outliers, swaps.

struct Stat {
  double mean = 0, max = 0;
  Json ToJson() const { return {{"mean_mm", mean}, {"max_mm", max}}; }
};
Stat ToStat(const VertexErrorStats& s) { return {s.mean_mm(), s.max_mm}; }

struct Row {
  std::string shot, markers;
  Stat sinew, facs, facs_unposed, targets;
  double sinew_s = 0, facs_s = 0;
  double seam_blend = 0, seam_other = 0, seam_truth = 0;
  // Mean vertex acceleration on the face mask, mm/frame² (solver/evaluation.h).
  double jitter_sinew = 0, jitter_facs = 0, jitter_truth = 0;
  std::vector<PoseParameters> theta;  // sinew's solved poses
};

std::vector<Eigen::MatrixX3d> SinewMeshes(const Puppet& p, const SolveResult& r, int threads) {
  std::vector<Eigen::MatrixX3d> m(r.theta.size());
  ParallelFor(0, int(m.size()), threads, [&](int f) { m[f] = p.EvaluateMesh(r.theta[f], r.gamma.row(f).transpose()); });
  return m;
}
std::vector<Eigen::MatrixX3d> FacsMeshes(const FacsRig& rig, const FacsSolveResult& r) {
  std::vector<Eigen::MatrixX3d> m(r.values.rows());
  for (int f = 0; f < int(m.size()); ++f) m[f] = FacsMesh(rig, r.values.row(f).transpose());
  return m;
}

// --set name=value: mfilter (marker filter half-width, both solvers), mrobust, mrmin, mfill, madapt, mmax, mcoh, smooth
// (strain smoothness weight), snoise (its noise scale), prior (strain prior weight), pfloor (its
// noise floor), smarker, starget, ridge, alt, fsmooth / fridge (the FACS baseline's).
void ApplySet(const std::vector<std::pair<std::string, double>>& sets, SolveOptions* so, FacsBaselineOptions* fo) {
  for (const auto& [k, v] : sets) {
    if (k == "mfilter") so->marker_filter.half_width_frames = fo->marker_filter.half_width_frames = int(v);
    else if (k == "mrobust") so->marker_filter.robust_iterations = fo->marker_filter.robust_iterations = int(v);
    else if (k == "mfill") so->marker_filter.fill_gaps_frames = fo->marker_filter.fill_gaps_frames = int(v);
    else if (k == "mrmin") so->marker_filter.robust_min_mm = fo->marker_filter.robust_min_mm = v;
    else if (k == "mmax") so->marker_filter.max_half_width_frames = fo->marker_filter.max_half_width_frames = int(v);
    else if (k == "mcoh") so->marker_filter.coherent_robustness = fo->marker_filter.coherent_robustness = v != 0;
    else if (k == "madapt") so->marker_filter.adaptive_width = fo->marker_filter.adaptive_width = v != 0;
    else if (k == "smooth") so->strain.smoothness_weight = v;
    else if (k == "snoise") so->strain.smoothness_noise_mm = v;
    else if (k == "prior") so->strain.prior_weight = v;
    else if (k == "pfloor") so->strain.prior_noise_floor_mm = v;
    else if (k == "wprior") so->strain.window_prior = v != 0;
    else if (k == "wpit") so->strain.window_prior_iterations = int(v);
    else if (k == "wpweight") so->strain.window_prior_weight = v;
    else if (k == "wpfloor") so->strain.window_prior_floor = v;
    else if (k == "wpgate") so->strain.window_prior_min_noise_mm = v;
    else if (k == "smarker") so->strain.marker_weight = v;
    else if (k == "starget") so->strain.target_weight = v;
    else if (k == "ridge") so->strain.ridge_weight = v;
    else if (k == "smargin") so->strain.bound_margin = v;
    else if (k == "alt") so->alternations = int(v);
    else if (k == "pstart") so->pose_start_from_targets = v != 0;
    else if (k == "pproj") so->pose.project_strains = v != 0;
    else if (k == "pridge") so->pose.projection_ridge = v;
    else if (k == "pjaw") so->pose.jaw_prior_weight = v;
    else if (k == "pjawacc") so->pose.jaw_acceleration_weight = v;
    else if (k == "pprotacc") so->pose.jaw_protrusion_acceleration_weight = v;
    else if (k == "peyeacc") so->pose.eye_acceleration_weight = v;
    else if (k == "peyeprior") so->pose.eye_prior_weight = v;
    else if (k == "piter") so->pose.max_iterations = int(v);
    else if (k == "phuber") so->pose.marker_loss_scale_mm = v;
    else if (k == "ptarget") so->pose.target_weight = v;
    else if (k == "paltall") so->alternation_all_vertices = v != 0;
    else if (k == "paltit") so->alternation_pose_iterations = int(v);
    else if (k == "fsmooth") fo->smoothness_weight = v;
    else if (k == "fridge") fo->ridge_weight = v;
    else SINEW_THROW_INPUT() << "solver_bench: unknown --set " << k;
  }
}

Row SolveOne(const Puppet& puppet, const FacsRig& posed, const FacsRig& unposed, const SolveMarkers& markers,
             const std::vector<Eigen::MatrixX3d>& truth, int threads, double target_noise_mm, const Args& a,
             const std::vector<PoseParameters>* jaw_keys = nullptr) {
  Row row;
  SolveOptions so;
  so.threads = threads;
  FacsBaselineOptions fo;
  fo.threads = threads;
  ApplySet(a.sets, &so, &fo);
  if (jaw_keys != nullptr)
    for (int f = 0; f < int(jaw_keys->size()); ++f) so.jaw_keys[f] = (*jaw_keys)[f].segment<3>(kThetaJaw);
  if (target_noise_mm > 0) {
    so.target_noise_from_markers = false;
    so.pseudo_inverse.noise_mm = target_noise_mm;
  }
  auto t0 = std::chrono::steady_clock::now();
  const SolveResult sr = Solve(puppet, markers, so);
  row.sinew_s = Since(t0);
  row.theta = sr.theta;
  if (std::getenv("SINEW_BENCH_FILTER_STATS"))
    std::fprintf(stderr, "  marker filter (%.3f s): %s\n", sr.summary.marker_filter_s,
                 sr.summary.marker_filter.ToJson().dump().c_str());
  EvaluateSolveOptions eo;
  eo.puppet = &puppet;
  eo.markers = &markers;
  eo.marker_filter = so.marker_filter;
  eo.pseudo_inverse.threads = threads;
  for (const WindowSolveSummary& w : sr.summary.windows) eo.windows.push_back(w.window);
  const SolveEvaluation es = EvaluateSolve(SinewMeshes(puppet, sr, threads), truth, puppet.face_mask, eo);
  row.sinew = ToStat(es.solve);
  row.targets = ToStat(es.targets);
  row.jitter_sinew = es.jitter_solve;
  row.jitter_truth = es.jitter_truth;
  if (es.has_seams)
    row.seam_blend = es.seams.max_acceleration_blend, row.seam_other = es.seams.max_acceleration_other,
    row.seam_truth = es.seams.truth_max_acceleration_blend;
  if (a.facs == "none") return row;
  t0 = std::chrono::steady_clock::now();
  const FacsSolveResult fr = SolveFacsBaseline(posed, markers, fo);
  row.facs_s = Since(t0);
  const SolveEvaluation ef = EvaluateSolve(FacsMeshes(posed, fr), truth, puppet.face_mask);
  row.facs = ToStat(ef.solve);
  row.jitter_facs = ef.jitter_solve;
  if (a.facs == "posed") {
    row.facs_unposed = row.facs;
    return row;
  }
  const FacsSolveResult fu = SolveFacsBaseline(unposed, markers, fo);
  row.facs_unposed = ToStat(EvaluateSolve(FacsMeshes(unposed, fu), truth, puppet.face_mask).solve);
  return row;
}

std::string Cell(const Stat& s) {
  char b[64];
  std::snprintf(b, sizeof(b), "%.3f (%.2f)", s.mean, s.max);
  return b;
}

// A shot's true θ per frame (truth/poses.json); with the generator's pivot, its head_from_jaw in
// the imported puppet's canonical jaw controls.
std::vector<PoseParameters> TruePoses(const Puppet& puppet, const std::string& shot_dir,
                                      const Eigen::Vector3d* generator_pivot) {
  PoseTrack poses = ReadPoses(JoinPath(shot_dir, "truth/poses.json"));
  if (generator_pivot != nullptr)
    poses = WithCanonicalJawControls(std::move(poses), *generator_pivot,
                                     puppet.joint_rest_positions[int(Joint::kJaw)]);
  std::vector<PoseParameters> theta;
  for (const auto& frame : poses.frames) theta.push_back(PoseParametersFromFrame(frame));
  return theta;
}

// The rig's floor on a shot (RigFloorErrors, solver/evaluation.h): every truth frame at its
// true pose with the strain displacement free, fitted by least squares to the truth mesh on the
// face mask, over at most 120 evenly strided frames.
Stat RigFloor(const Puppet& puppet,
              const std::string& shot_dir,
              const std::vector<Eigen::MatrixX3d>& truth,
              const Eigen::Vector3d* generator_pivot,
              int threads) {
  const std::vector<PoseParameters> all = TruePoses(puppet, shot_dir, generator_pivot);
  const int F = int(truth.size());
  if (int(all.size()) != F)
    SINEW_THROW_INPUT() << JoinPath(shot_dir, "truth/poses.json") << ": expected " << F << " frames";
  const int stride = std::max(1, (F + 119) / 120);
  std::vector<PoseParameters> theta;
  std::vector<Eigen::MatrixX3d> frames;
  for (int f = 0; f < F; f += stride) {
    theta.push_back(all[f]);
    frames.push_back(truth[f]);
  }
  return ToStat(RigFloorErrors(puppet, theta, frames, puppet.face_mask, threads));
}

// The rig at the markers, for the markers' floors: the truth poses (in the puppet's canonical
// jaw controls when the generator's pivot is given) and the puppet's rows of `extra` vertices plus
// every marker-triangle vertex.
struct MarkerRig {
  std::vector<PoseParameters> theta;  // per frame
  PuppetRows rows;
  std::vector<int> slot;  // vertex id → row, −1 when not a row
};
MarkerRig MakeMarkerRig(const Puppet& puppet, const std::string& shot_dir, const Eigen::Vector3d* generator_pivot,
                        const SolveMarkers& markers, std::vector<int> ids) {
  MarkerRig m;
  m.theta = TruePoses(puppet, shot_dir, generator_pivot);
  for (const MarkerEmbedding& e : markers.embeddings)
    for (int c = 0; c < 3; ++c) ids.push_back(e.vertices[c]);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  m.slot.assign(puppet.num_vertices(), -1);
  for (int i = 0; i < int(ids.size()); ++i) m.slot[ids[i]] = i;
  m.rows = puppet.Rows(ids);
  return m;
}
// At frame f: the rig's rows at γ = 0 (`base`, `d_gamma`) and, at the markers, ∂/∂γ (Jm, 3M × S)
// and the observed positions less the rig's (r).
struct MarkerFrame {
  Eigen::VectorXd base, r;
  Eigen::MatrixXd d_gamma, Jm;
};
MarkerFrame EvaluateMarkerFrame(const Puppet& puppet, const MarkerRig& rig, const SolveMarkers& markers,
                                const Eigen::MatrixXd& observed, int f) {
  const int M = markers.num_markers(), S = puppet.num_strains();
  MarkerFrame out;
  PuppetJacobians j;
  out.base = puppet.Evaluate(rig.rows, rig.theta[f], Eigen::VectorXd::Zero(S), &j,
                             StrainMapping::kLinear);
  out.d_gamma = std::move(j.d_gamma);
  out.Jm = Eigen::MatrixXd::Zero(3 * M, S);
  out.r.resize(3 * M);
  for (int k = 0; k < M; ++k) {
    const MarkerEmbedding& e = markers.embeddings[k];
    Eigen::Vector3d b = e.offset_mm;
    for (int c = 0; c < 3; ++c) {
      const int s = rig.slot[e.vertices[c]];
      b += e.weights[c] * out.base.segment<3>(3 * s);
      out.Jm.middleRows(3 * k, 3) += e.weights[c] * out.d_gamma.middleRows(3 * s, 3);
    }
    out.r.segment<3>(3 * k) = observed.row(f).segment<3>(3 * k).transpose() - b;
  }
  return out;
}
// The frames a floor is evaluated on: at most 120 of F, evenly strided.
std::vector<int> FloorFrames(int F) {
  const int stride = std::max(1, (F + 119) / 120);
  std::vector<int> frames;
  for (int f = 0; f < F; f += stride) frames.push_back(f);
  return frames;
}
// The strain prior's precision (Σ + 10⁻⁶ mean(diag Σ) I)⁻¹.
Eigen::MatrixXd StrainPrecision(const Puppet& puppet) {
  const Eigen::MatrixXd& C = puppet.strain_prior.covariance;
  const int S = int(C.rows());
  return (C + 1e-6 * C.diagonal().mean() * Eigen::MatrixXd::Identity(S, S)).inverse();
}

// The markers' floor on a shot: every truth frame (at most 120, strided) at its true pose, the
// strain displacement g fitted to the truth's marker positions only (the marker embeddings of
// `markers`: barycentric rows of the rig plus the head-space offset) and evaluated on the face
// mask. noise_mm 0: plain least squares (what the markers determine at all); otherwise the
// `observed` markers (F × 3M, head space) have noise of that σ and g is the MAP estimate under the puppet's strain prior,
// ‖J g − r‖²/σ² + prior_scale (g − μ)ᵀ Σ⁻¹ (g − μ): the Bayes estimate when prior_scale is 1.
// No solve through this puppet reads the markers better at the true pose when the prior holds.
// `theta`: these poses instead of the truth's (e.g. a solve's, to see what its pose costs).
Stat MarkerFloor(const Puppet& puppet, const std::string& shot_dir, const std::vector<Eigen::MatrixX3d>& truth,
                 const Eigen::Vector3d* generator_pivot, const SolveMarkers& markers, const Eigen::MatrixXd& observed,
                 double noise_mm, double prior_scale, int threads,
                 const std::vector<PoseParameters>* theta = nullptr) {
  MarkerRig rig = MakeMarkerRig(puppet, shot_dir, generator_pivot, markers, puppet.face_mask);
  if (theta != nullptr) rig.theta = *theta;
  const int F = int(truth.size()), S = puppet.num_strains();
  Eigen::MatrixXd precision = Eigen::MatrixXd::Zero(S, S);
  Eigen::VectorXd mu = Eigen::VectorXd::Zero(S);
  if (noise_mm > 0 && !puppet.strain_prior.empty()) {
    precision = prior_scale * StrainPrecision(puppet);
    mu = puppet.strain_prior.mean;
  }
  const std::vector<int> frames = FloorFrames(F);
  std::vector<VertexErrorStats> per(frames.size());
  ParallelFor(0, int(frames.size()), threads, [&](int i) {
    const int f = frames[i];
    const MarkerFrame m = EvaluateMarkerFrame(puppet, rig, markers, observed, f);
    const double w = noise_mm > 0 ? 1.0 / (noise_mm * noise_mm) : 1.0;
    Eigen::MatrixXd H = w * m.Jm.transpose() * m.Jm + precision;
    H.diagonal().array() += 1e-10 * (1.0 + H.diagonal().maxCoeff());
    const Eigen::VectorXd g = H.ldlt().solve(w * m.Jm.transpose() * m.r + precision * mu);
    const Eigen::VectorXd x = m.base + m.d_gamma * g;
    for (int v : puppet.face_mask) per[i].Add((x.segment<3>(3 * rig.slot[v]) - truth[f].row(v).transpose()).norm());
  });
  VertexErrorStats s;
  for (const VertexErrorStats& p : per) s.Merge(p);
  return ToStat(s);
}

// The markers' floor with time: all frames at their true poses, g_t the joint MAP estimate under
// the strain prior and a Gauss–Markov prior on the strains' change, whitened by the prior:
//   Σ_t ‖J_t g_t − r_t‖²/σ² + s (g_t − μ)ᵀΣ⁻¹(g_t − μ) + λ Σ_t (Δᵏg_t)ᵀΣ⁻¹(Δᵏg_t),
// k = 1 (velocity) or 2 (acceleration); solved by conjugate gradients with block-Jacobi
// preconditioning; evaluated on the face mask at most 120 strided frames.
Stat MarkerFloorTemporal(const Puppet& puppet, const std::string& shot_dir, const std::vector<Eigen::MatrixX3d>& truth,
                         const Eigen::Vector3d* generator_pivot, const SolveMarkers& markers,
                         const Eigen::MatrixXd& observed, double noise_mm, double prior_scale, double lambda,
                         int order, int threads) {
  const MarkerRig rig = MakeMarkerRig(puppet, shot_dir, generator_pivot, markers, {});
  const int F = int(truth.size()), S = puppet.num_strains();
  const Eigen::MatrixXd Pw = StrainPrecision(puppet);
  const Eigen::VectorXd& mu = puppet.strain_prior.mean;
  const double w = 1.0 / (noise_mm * noise_mm);
  std::vector<Eigen::MatrixXd> A(F);
  Eigen::MatrixXd b(S, F);
  ParallelFor(0, F, threads, [&](int f) {
    const MarkerFrame m = EvaluateMarkerFrame(puppet, rig, markers, observed, f);
    A[f] = w * m.Jm.transpose() * m.Jm + prior_scale * Pw;
    b.col(f) = w * m.Jm.transpose() * m.r + prior_scale * Pw * mu;
  });
  // The temporal operator D (rows of Δᵏ) applied as Dᵀ D through the stencil.
  auto apply = [&](const Eigen::MatrixXd& x) {
    Eigen::MatrixXd y(S, F);
    for (int f = 0; f < F; ++f) y.col(f) = A[f] * x.col(f);
    Eigen::MatrixXd d;
    if (order == 1) {
      d = x.rightCols(F - 1) - x.leftCols(F - 1);  // (F−1) differences
      Eigen::MatrixXd dt = Eigen::MatrixXd::Zero(S, F);
      dt.rightCols(F - 1) += d;
      dt.leftCols(F - 1) -= d;
      y += lambda * Pw * dt;
    } else {
      d = x.rightCols(F - 2) - 2 * x.middleCols(1, F - 2) + x.leftCols(F - 2);
      Eigen::MatrixXd dt = Eigen::MatrixXd::Zero(S, F);
      dt.rightCols(F - 2) += d;
      dt.middleCols(1, F - 2) -= 2 * d;
      dt.leftCols(F - 2) += d;
      y += lambda * Pw * dt;
    }
    return y;
  };
  const double diag = order == 1 ? 2.0 : 6.0;
  std::vector<Eigen::LDLT<Eigen::MatrixXd>> pre(F);
  Eigen::MatrixXd x(S, F);
  for (int f = 0; f < F; ++f) {
    pre[f].compute(A[f] + diag * lambda * Pw);
    x.col(f) = pre[f].solve(b.col(f));
  }
  Eigen::MatrixXd r = b - apply(x), z(S, F);
  for (int f = 0; f < F; ++f) z.col(f) = pre[f].solve(r.col(f));
  Eigen::MatrixXd p = z;
  double rz = (r.array() * z.array()).sum();
  const double r0 = r.norm();
  for (int it = 0; it < 2000 && r.norm() > 1e-10 * r0; ++it) {
    const Eigen::MatrixXd q = apply(p);
    const double alpha = rz / (p.array() * q.array()).sum();
    x += alpha * p;
    r -= alpha * q;
    for (int f = 0; f < F; ++f) z.col(f) = pre[f].solve(r.col(f));
    const double rz_new = (r.array() * z.array()).sum();
    p = z + (rz_new / rz) * p;
    rz = rz_new;
  }
  const PuppetRows mask_rows = puppet.Rows(puppet.face_mask);
  const std::vector<int> frames = FloorFrames(F);
  std::vector<VertexErrorStats> per(frames.size());
  ParallelFor(0, int(frames.size()), threads, [&](int i) {
    const int f = frames[i];
    const Eigen::VectorXd m = puppet.Evaluate(mask_rows, rig.theta[f], x.col(f),
                                              nullptr, StrainMapping::kLinear);
    for (int v = 0; v < int(puppet.face_mask.size()); ++v)
      per[i].Add((m.segment<3>(3 * v) - truth[f].row(puppet.face_mask[v]).transpose()).norm());
  });
  VertexErrorStats st;
  for (const VertexErrorStats& q : per) st.Merge(q);
  return ToStat(st);
}

// A held-out shot of the ICT world (truth only: the benchmark makes its own marker conditions).
void PrepareIctShot(const Args& a, const std::string& shot_dir, uint64_t seed) {
  if (a.reuse && FileExists(JoinPath(shot_dir, "truth/meshes.npy"))) return;
  synth::IctShotOptions s;
  s.world_dir = SynthDir(a);
  s.markers_path = JoinPath(ActorDir(a), "markers.json");
  s.out_dir = shot_dir;
  s.frames = 400;
  s.seed = seed;
  s.noise_mm = 0.0;
  s.threads = a.threads;
  std::fprintf(stderr, "solver_bench: ICT world shot %s (seed %llu)\n", shot_dir.c_str(), (unsigned long long)seed);
  synth::RunIctShot(s);
}

// Linear floors on the face mask (head space): each truth frame (at most 120, strided) fitted
// by least squares with the mean and the leading principal components of the training frames (at
// most 1,000, strided) at several ranks, and with the FACS rig's posed shapes (no bounds).
std::vector<std::pair<std::string, Stat>> LinearFloors(const Puppet& puppet,
                                                       const std::string& dataset_dir,
                                                       const std::vector<std::string>& train_clips,
                                                       const FacsRig& facs,
                                                       const std::vector<Eigen::MatrixX3d>& truth) {
  const std::vector<int>& mask = puppet.face_mask;
  const int m = int(mask.size()), N = puppet.num_vertices();
  auto masked = [&](const Eigen::MatrixX3d& V) {
    Eigen::VectorXd d(3 * m);
    for (int i = 0; i < m; ++i) d.segment<3>(3 * i) = (V.row(mask[i]) - puppet.neutral.row(mask[i])).transpose();
    return d;
  };
  const DatasetIndex index = ReadDatasetIndex(dataset_dir);
  long total = 0;
  for (const ClipInfo& c : index.clips)
    if (std::count(train_clips.begin(), train_clips.end(), c.name)) total += c.num_frames;
  const long stride = std::max<long>(1, (total + 999) / 1000);
  std::vector<Eigen::VectorXd> cols;
  long g = 0;
  for (const ClipInfo& c : index.clips) {
    if (!std::count(train_clips.begin(), train_clips.end(), c.name)) continue;
    const ClipMeshes meshes = ReadClipMeshes(JoinPath(ClipDir(dataset_dir, c.name), "meshes.npy"), N);
    for (int f = 0; f < meshes.num_frames; ++f, ++g)
      if (g % stride == 0) cols.push_back(masked(meshes.Frame(f)));
  }
  const int n = int(cols.size());
  Eigen::MatrixXd D(3 * m, n);
  for (int j = 0; j < n; ++j) D.col(j) = cols[j];
  const Eigen::VectorXd mean = D.rowwise().mean();
  D.colwise() -= mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(D.transpose() * D);
  Eigen::MatrixXd S(3 * m, facs.shapes.cols());
  for (int i = 0; i < m; ++i) S.middleRows(3 * i, 3) = facs.shapes.middleRows(3 * mask[i], 3);
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> facs_qr(S);
  const int F = int(truth.size()), fstride = std::max(1, (F + 119) / 120);
  std::vector<std::pair<std::string, Stat>> out;
  auto accumulate = [&](const std::string& name, const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& fit) {
    double sum = 0, mx = 0;
    long count = 0;
    for (int f = 0; f < F; f += fstride) {
      const Eigen::VectorXd d = masked(truth[f]);
      const Eigen::VectorXd r = d - fit(d);
      for (int i = 0; i < m; ++i) {
        const double e = r.segment<3>(3 * i).norm();
        sum += e;
        mx = std::max(mx, e);
        ++count;
      }
    }
    out.push_back({name, Stat{sum / std::max(1L, count), mx}});
  };
  for (int rank : {25, 50, 100, 200}) {
    if (rank > n) continue;
    // The rank leading components: eigenvectors of DᵀD with the largest eigenvalues.
    Eigen::MatrixXd U = D * eig.eigenvectors().rightCols(rank);
    for (int k = 0; k < rank; ++k) U.col(k).normalize();
    accumulate("PCA-" + std::to_string(rank), [&](const Eigen::VectorXd& d) {
      return Eigen::VectorXd(mean + U * (U.transpose() * (d - mean)));
    });
  }
  accumulate("FACS-" + std::to_string(facs.shapes.cols()),
             [&](const Eigen::VectorXd& d) { return Eigen::VectorXd(S * facs_qr.solve(d)); });
  return out;
}

// The markers' floors of a shot (MarkerFloor, MarkerFloorTemporal): what these markers tell of
// the face at the true pose, exactly and at 0.2 mm noise, frame by frame and over time, each the
// best over its prior settings (chosen on the truth: a floor, not a method).
struct MarkerFloorRow {
  Stat exact, per_frame, in_time;
  std::string per_frame_setting, in_time_setting;
};
// The markers the floors read: the truth's head-space positions (F × 3M), matched to the puppet
// (all visible), and the same with 0.2 mm Gaussian noise (seeded by the shot).
struct FloorMarkers {
  SolveMarkers exact;
  Eigen::MatrixXd head, noisy;
};
FloorMarkers MakeFloorMarkers(const Puppet& puppet, const Actor& actor, const Eigen::MatrixXd& head,
                              const std::vector<std::string>& names, const Eigen::MatrixX3d& neutral_markers,
                              double fps, int shot_index) {
  FloorMarkers m;
  m.exact = MatchMarkers(puppet, actor.markers, Corrupt(head, names, neutral_markers, fps, {0.0, 0.0, 0, 0}, 1));
  m.head = head;
  m.noisy = head;
  Random rng(4242 + uint64_t(shot_index));
  for (int f = 0; f < int(head.rows()); ++f)
    for (int c = 0; c < int(head.cols()); ++c) m.noisy(f, c) += 0.2 * rng.Normal();
  return m;
}
// SINEW_BENCH_DUMP_FLOOR: the markers' floor problem of a shot as arrays, for studying priors
// outside sinew: DIR/floor_SHOT_{jm,r_noisy,r_exact,theta}.npy (every frame at its true pose: Jm
// stacked F·3M × S, the residuals at γ = 0, F × 3M, and θ, F × P).
void DumpFloorProblem(const Args& a, const Puppet& puppet, const std::string& shot_dir, const std::string& name,
                      const FloorMarkers& m, const Eigen::Vector3d* pivot) {
  const MarkerRig rig = MakeMarkerRig(puppet, shot_dir, pivot, m.exact, {});
  const int F = int(m.head.rows()), M = m.exact.num_markers(), S = puppet.num_strains();
  Eigen::MatrixXd jm(F * 3 * M, S), rn(F, 3 * M), re(F, 3 * M), th(F, kNumPoseParameters);
  ParallelFor(0, F, a.threads, [&](int f) {
    const MarkerFrame n = EvaluateMarkerFrame(puppet, rig, m.exact, m.noisy, f);
    jm.middleRows(f * 3 * M, 3 * M) = n.Jm;
    rn.row(f) = n.r.transpose();
    re.row(f) = rn.row(f) - (m.noisy.row(f) - m.head.row(f));  // r is the observation less the rig's
    th.row(f) = rig.theta[f].transpose();
  });
  const std::string base = JoinPath(a.out, "floor_" + name + "_");
  WriteNpy(base + "jm.npy", MatrixToNpy(jm));
  WriteNpy(base + "r_noisy.npy", MatrixToNpy(rn, NpyDtype::kFloat64));
  WriteNpy(base + "r_exact.npy", MatrixToNpy(re, NpyDtype::kFloat64));
  WriteNpy(base + "theta.npy", MatrixToNpy(th, NpyDtype::kFloat64));
}
MarkerFloorRow MarkerFloors(const Args& a, const Puppet& puppet, const std::string& shot_dir,
                            const std::vector<Eigen::MatrixX3d>& truth, const FloorMarkers& m,
                            const Eigen::Vector3d* pivot) {
  const SolveMarkers& exact = m.exact;
  const Eigen::MatrixXd& noisy = m.noisy;
  MarkerFloorRow row;
  row.exact = MarkerFloor(puppet, shot_dir, truth, pivot, exact, m.head, 0.0, 0.0, a.threads);
  row.per_frame.mean = row.in_time.mean = 1e300;
  char setting[96];
  for (double scale : {0.3, 1.0}) {
    const Stat st = MarkerFloor(puppet, shot_dir, truth, pivot, exact, noisy, 0.2, scale, a.threads);
    std::snprintf(setting, sizeof(setting), "prior x%.1f", scale);
    std::fprintf(stderr, "solver_bench: markers' floor, 0.2 mm, frame by frame, %s: %s\n", setting, Cell(st).c_str());
    if (st.mean < row.per_frame.mean) row.per_frame = st, row.per_frame_setting = setting;
  }
  for (const auto& [order, lambda] : std::vector<std::pair<int, double>>{{1, 3.0}, {1, 10.0}, {2, 1.0}, {2, 3.0}, {2, 10.0}, {2, 30.0}}) {
    const Stat st = MarkerFloorTemporal(puppet, shot_dir, truth, pivot, exact, noisy, 0.2, 0.3, lambda, order, a.threads);
    std::snprintf(setting, sizeof(setting), "prior x0.3, %s x%g", order == 1 ? "velocity" : "acceleration", lambda);
    std::fprintf(stderr, "solver_bench: markers' floor, 0.2 mm, in time, %s: %s\n", setting, Cell(st).c_str());
    if (st.mean < row.in_time.mean) row.in_time = st, row.in_time_setting = setting;
  }
  return row;
}

// SINEW_BENCH_POSE_FLOOR: what the pose step costs the strains. The markers' floors at sinew's
// solved poses instead of the truth's, θ's rms error and bias per control, the exact floor with
// the jaw or the eyes alone taken from the solve, and the poses (DIR/pose_NAME.csv: the truth's
// θ, then sinew's, a frame per line).
void ReportPoseDiagnostics(const Puppet& puppet, const Args& a, const std::string& shot_dir, const std::string& name,
                           const std::vector<Eigen::MatrixX3d>& truth, const Eigen::Vector3d* pivot,
                           const FloorMarkers& m, const std::vector<PoseParameters>& theta) {
  const int F = int(truth.size());
  auto floor = [&](const Eigen::MatrixXd& observed, double noise_mm, double prior_scale,
                   const std::vector<PoseParameters>& poses) {
    return Cell(MarkerFloor(puppet, shot_dir, truth, pivot, m.exact, observed, noise_mm, prior_scale, a.threads, &poses));
  };
  std::fprintf(stderr, "  markers' floor at sinew's poses: exact %s, 0.2 mm per frame (prior x0.3) %s\n",
               floor(m.head, 0.0, 0.0, theta).c_str(), floor(m.noisy, 0.2, 0.3, theta).c_str());
  const std::vector<PoseParameters> truth_theta = TruePoses(puppet, shot_dir, pivot);
  PoseParameters rms = PoseParameters::Zero(), bias = PoseParameters::Zero();
  std::vector<PoseParameters> solved_jaw = truth_theta, solved_eyes = theta;
  std::string csv;
  for (int f = 0; f < F; ++f) {
    const PoseParameters d = theta[f] - truth_theta[f];
    rms += d.cwiseAbs2() / F;
    bias += d / F;
    solved_jaw[f].segment<3>(kThetaJaw) = theta[f].segment<3>(kThetaJaw);
    solved_eyes[f].segment<3>(kThetaJaw) = truth_theta[f].segment<3>(kThetaJaw);
    for (int i = 0; i < kNumPoseParameters; ++i) csv += std::to_string(truth_theta[f][i]) + ",";
    for (int i = 0; i < kNumPoseParameters; ++i)
      csv += std::to_string(theta[f][i]) + (i + 1 < kNumPoseParameters ? "," : "\n");
  }
  WriteFileAtomic(JoinPath(a.out, "pose_" + name + ".csv"), csv);
  rms = rms.cwiseSqrt();
  std::fprintf(stderr, "  pose error rms (bias): jaw %.4f (%.4f) %.4f (%.4f) %.4f (%.4f), eyes %.4f %.4f %.4f %.4f rad\n",
               rms[0], bias[0], rms[1], bias[1], rms[2], bias[2], rms[3], rms[4], rms[5], rms[6]);
  std::fprintf(stderr, "  exact floor with sinew's jaw only %s, with sinew's eyes only %s\n",
               floor(m.head, 0.0, 0.0, solved_jaw).c_str(), floor(m.head, 0.0, 0.0, solved_eyes).c_str());
}


int RunAccuracy(const Args& a) {
  const auto start = std::chrono::steady_clock::now();
  MakeDirectories(a.out);
  PrepareActor(a);
  const Scale sc = ScaleOf(a.scale);
  const std::string puppet_dir = JoinPath(a.out, "puppet");
  const Puppet puppet = ReadPuppet(puppet_dir);
  const Actor actor = ReadActor(ActorDir(a));
  const FacsRig unposed = FacsRigFromPuppet(puppet);
  FacsRig posed;
  posed.neutral = puppet.neutral;
  posed.shapes = PosedShapes(puppet, DatasetDir(a), ReportClips(puppet_dir, "train_clips"),
                             int(puppet.facs_shapes.cols()));
  Eigen::Vector3d generator_pivot = Eigen::Vector3d::Zero();
  if (Ict(a)) {
    generator_pivot = synth::IctWorld(synth::ReadIctWorld(SynthDir(a))).hinge_point();
  } else if (Imported(a)) {
    generator_pivot =
        ReadActor(JoinPath(SynthDir(a), "actor")).joint_rest_positions[int(Joint::kJaw)];
  }
  const Eigen::MatrixX3d neutral_markers = actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces);
  const std::vector<std::string> names = actor.markers.Names();
  const int M = int(names.size());

  std::vector<Row> rows;
  // The rig's floor per shot (RigFloor): more freedom than any solve through this puppet has.
  std::vector<Stat> floors;
  std::vector<std::vector<std::pair<std::string, Stat>>> linear_floors;
  std::vector<MarkerFloorRow> marker_floors;
  const uint64_t seeds[3] = {101, 202, 303};
  const int num_shots = Ict(a) ? 2 : 3;
  for (int si = 0; si < num_shots; ++si) {
    const std::string shot_name = "shot" + std::to_string(si + 1);
    const std::string shot_dir = JoinPath(a.out, shot_name);
    double fps = 60.0;
    if (Ict(a)) {
      PrepareIctShot(a, shot_dir, seeds[si]);
    } else {
      PrepareShot(a, actor, neutral_markers, shot_dir, seeds[si], sc.shot_frames);
      fps = ReadShot(shot_dir).fps;
    }
    const ClipMeshes truth_meshes = ReadClipMeshes(JoinPath(shot_dir, "truth/meshes.npy"), puppet.num_vertices());
    std::vector<Eigen::MatrixX3d> truth(truth_meshes.num_frames);
    for (int f = 0; f < truth_meshes.num_frames; ++f) truth[f] = truth_meshes.Frame(f);
    const int F = int(truth.size());
    // Head-space truth markers: the generator's (synthetic shots) or the layout on the truth skin.
    Eigen::MatrixXd head(F, 3 * M);
    if (Ict(a)) {
      for (int f = 0; f < F; ++f) {
        const Eigen::MatrixX3d p = actor.markers.Evaluate(truth[f], actor.neutral.faces);
        for (int k = 0; k < M; ++k) head.row(f).segment<3>(3 * k) = p.row(k);
      }
    } else {
      head = HeadSpaceTruthMarkers(ReadShot(shot_dir), F, M);
    }
    const FloorMarkers floor_markers = MakeFloorMarkers(puppet, actor, head, names, neutral_markers, fps, si);
    if (std::getenv("SINEW_BENCH_DUMP_FLOOR"))
      DumpFloorProblem(a, puppet, shot_dir, shot_name, floor_markers, Imported(a) ? &generator_pivot : nullptr);
    if (a.floors) {
    floors.push_back(
        RigFloor(puppet, shot_dir, truth, Imported(a) ? &generator_pivot : nullptr, a.threads));
    linear_floors.push_back(LinearFloors(puppet, DatasetDir(a), ReportClips(puppet_dir, "train_clips"), posed, truth));
    for (const auto& [name, st] : linear_floors.back())
      std::fprintf(stderr, "solver_bench: %s: %s fitted to every truth frame: %s\n", shot_name.c_str(), name.c_str(),
                   Cell(st).c_str());
    std::fprintf(stderr, "solver_bench: %s: the rig fitted to every truth frame: %s\n", shot_name.c_str(),
                 Cell(floors.back()).c_str());
    marker_floors.push_back(MarkerFloors(a, puppet, shot_dir, truth, floor_markers,
                                         Imported(a) ? &generator_pivot : nullptr));
    }
    if (a.floors_only) continue;
    struct Variant {
      std::string name;
      Corruption c;
    };
    std::vector<Variant> variants = {{"3d", {0.2, 0.03, 0, 0}}, {"2d", {}}, {"outliers", {0.2, 0.03, 0.05, 0.01}},
                                     {"drop20", {0.2, 0.20, 0, 0}}};
    if (Ict(a)) variants.erase(variants.begin() + 1);  // the ICT world has no cameras
    // Exact markers (no noise, none missing), on request only: what the solve does without noise.
    if (!a.variants.empty()) variants.push_back({"exact", {0, 0, 0, 0}});
    if (!a.variants.empty())
      variants.erase(std::remove_if(variants.begin(), variants.end(),
                                    [&](const Variant& v) { return ("," + a.variants + ",").find("," + v.name + ",") == std::string::npos; }),
                     variants.end());
    for (size_t vi = 0; vi < variants.size(); ++vi) {
      const Variant& v = variants[vi];
      Tracks3d tracks = v.name == "2d" ? ReadTracks3d(JoinPath(shot_dir, "markers_head.c3d"), fps)
                                       : Corrupt(head, names, neutral_markers, fps, v.c, seeds[si] * 10 + vi);
      const SolveMarkers markers = MatchMarkers(puppet, actor.markers, tracks);
      std::fprintf(stderr, "solver_bench: %s / %s: solving (%d frames, %d markers)\n", shot_name.c_str(),
                   v.name.c_str(), markers.num_frames(), markers.num_markers());
      // SINEW_BENCH_TRUE_JAW: every frame's jaw held at the truth's (jaw keys), what a perfect jaw is worth.
      std::vector<PoseParameters> true_theta;
      if (std::getenv("SINEW_BENCH_TRUE_JAW"))
        true_theta = TruePoses(puppet, shot_dir, Imported(a) ? &generator_pivot : nullptr);
      Row row = SolveOne(puppet, posed, unposed, markers, truth, a.threads, a.target_noise_mm, a,
                         true_theta.empty() ? nullptr : &true_theta);
      row.shot = shot_name;
      row.markers = v.name;
      if (std::getenv("SINEW_BENCH_POSE_FLOOR") && (v.name == "3d" || v.name == "exact") && int(row.theta.size()) == F)
        ReportPoseDiagnostics(puppet, a, shot_dir, shot_name + "_" + v.name, truth,
                              Imported(a) ? &generator_pivot : nullptr, floor_markers, row.theta);
      std::fprintf(stderr, "  sinew %s  FACS %s  FACS-puppet %s  targets %s  (sinew %.1f s, FACS %.1f s)\n",
                   Cell(row.sinew).c_str(), Cell(row.facs).c_str(), Cell(row.facs_unposed).c_str(),
                   Cell(row.targets).c_str(), row.sinew_s, row.facs_s);
      rows.push_back(row);
    }
  }

  // Table.
  const std::map<std::string, std::string> label = {{"3d", "3D markers, 0.2 mm noise, 3% dropouts"},
                                                    {"2d", "triangulated, 0.2 px 2D noise, 3% dropouts"},
                                                    {"outliers", "3D + 5% outliers + 1% swaps"},
                                                    {"drop20", "3D, 20% dropouts"},
                                                    {"exact", "exact markers"}};
  std::string md = "| shot | markers | sinew | FACS | FACS, puppet's shapes | sinew / best FACS | pseudo-inverse targets |"
                   " jitter sinew / FACS / truth | sinew s | FACS s |\n|---|---|---|---|---|---|---|---|---|---|\n";
  Json jrows = Json::array();
  std::printf("%-6s %-9s %-16s %-16s %-7s %-16s %-16s\n", "shot", "markers", "sinew", "FACS", "ratio", "FACS-puppet",
              "targets");
  for (const Row& r : rows) {
    // Against the better of the two FACS rigs on this row.
    const double ratio = r.sinew.mean / std::max(1e-12, std::min(r.facs.mean, r.facs_unposed.mean));
    std::printf("%-6s %-9s %-16s %-16s %-7.2f %-16s %-16s\n", r.shot.c_str(), r.markers.c_str(), Cell(r.sinew).c_str(),
                Cell(r.facs).c_str(), ratio, Cell(r.facs_unposed).c_str(), Cell(r.targets).c_str());
    char line[512];
    std::snprintf(line, sizeof(line), "| %s | %s | %s | %s | %s | %.2f | %s | %.4f / %.4f / %.4f | %.1f | %.1f |\n",
                  r.shot.c_str(), label.at(r.markers).c_str(), Cell(r.sinew).c_str(), Cell(r.facs).c_str(),
                  Cell(r.facs_unposed).c_str(), ratio, Cell(r.targets).c_str(), r.jitter_sinew, r.jitter_facs,
                  r.jitter_truth, r.sinew_s, r.facs_s);
    md += line;
    jrows.push_back({{"shot", r.shot}, {"markers", r.markers}, {"sinew", r.sinew.ToJson()}, {"facs", r.facs.ToJson()},
                     {"facs_unposed", r.facs_unposed.ToJson()}, {"targets", r.targets.ToJson()},
                     {"sinew_over_facs_mean", ratio}, {"sinew_s", r.sinew_s}, {"facs_s", r.facs_s},
                     {"jitter_mm_per_frame2", {{"sinew", r.jitter_sinew}, {"facs", r.jitter_facs}, {"truth", r.jitter_truth}}},
                     {"seams", {{"max_acceleration_blend", r.seam_blend}, {"max_acceleration_other", r.seam_other},
                                {"truth_max_acceleration_blend", r.seam_truth}}}});
  }
  // The rig's floor against the FACS baseline: sinew cannot beat its own rig fitted to the truth.
  md += "\nThe rig's floor (every truth frame at its true pose, any strain displacement, least squares on the "
        "face mask) against the best FACS row of the shot:\n\n"
        "| shot | rig fitted to truth | best FACS (any markers) | floor / best FACS |\n|---|---|---|---|\n";
  Json jfloors = Json::array();
  for (int si = 0; si < int(floors.size()); ++si) {
    const std::string shot_name = "shot" + std::to_string(si + 1);
    double best = 1e300;
    for (const Row& r : rows)
      if (r.shot == shot_name) best = std::min({best, r.facs.mean, r.facs_unposed.mean});
    char line[256];
    std::snprintf(line, sizeof(line), "| %s | %s | %.3f | %.2f |\n", shot_name.c_str(), Cell(floors[si]).c_str(), best,
                  floors[si].mean / best);
    md += line;
    Json linear = Json::object();
    for (const auto& [name, st] : linear_floors[si]) linear[name] = st.ToJson();
    jfloors.push_back({{"shot", shot_name}, {"rig_fitted_to_truth", floors[si].ToJson()}, {"best_facs_mean_mm", best},
                       {"linear", linear}});
  }
  // Linear floors: how well a linear model of the training frames fits the held-out truth at all
  // (if one gets within 0.05 mm, the benchmark cannot tell methods apart).
  md += "\nLinear floors (each truth frame fitted by least squares on the face mask, head space): PCA of the "
        "training frames at several ranks, and the FACS rig's 200 posed shapes without bounds:\n\n| shot |";
  if (!linear_floors.empty()) {
    for (const auto& [name, st] : linear_floors[0]) md += " " + name + " |";
    md += "\n|---|";
    for (size_t k = 0; k < linear_floors[0].size(); ++k) md += "---|";
    md += "\n";
    for (int si = 0; si < int(linear_floors.size()); ++si) {
      md += "| shot" + std::to_string(si + 1) + " |";
      for (const auto& [name, st] : linear_floors[si]) md += " " + Cell(st) + " |";
      md += "\n";
    }
  }
  // Markers' floors: what the markers tell of the face at the true pose.
  md += "\nThe markers' floors (every truth frame at its true pose, the strain displacement fitted to the truth's "
        "marker positions only and evaluated on the face mask): exact markers by least squares; 0.2 mm noise by the "
        "MAP estimate under the strain prior, frame by frame and jointly over the shot with a Gauss-Markov prior on "
        "the strains' change, each the best of its settings:\n\n"
        "| shot | exact markers | 0.2 mm, frame by frame | 0.2 mm, in time | in time / best FACS |\n|---|---|---|---|---|\n";
  Json jmarker_floors = Json::array();
  for (int si = 0; si < int(marker_floors.size()); ++si) {
    const std::string shot_name = "shot" + std::to_string(si + 1);
    const MarkerFloorRow& m = marker_floors[si];
    double best = 1e300;
    for (const Row& r : rows)
      if (r.shot == shot_name) best = std::min({best, r.facs.mean, r.facs_unposed.mean});
    char line[512], ratio[32] = "-";
    if (best < 1e300) std::snprintf(ratio, sizeof(ratio), "%.2f", m.in_time.mean / best);
    std::snprintf(line, sizeof(line), "| %s | %s | %s (%s) | %s (%s) | %s |\n", shot_name.c_str(), Cell(m.exact).c_str(),
                  Cell(m.per_frame).c_str(), m.per_frame_setting.c_str(), Cell(m.in_time).c_str(),
                  m.in_time_setting.c_str(), ratio);
    md += line;
    jmarker_floors.push_back({{"shot", shot_name}, {"exact", m.exact.ToJson()}, {"per_frame", m.per_frame.ToJson()},
                              {"per_frame_setting", m.per_frame_setting}, {"in_time", m.in_time.ToJson()},
                              {"in_time_setting", m.in_time_setting}});
  }
  // Robustness: outliers vs clean 3D, 20 % dropouts vs FACS without dropouts.
  md += "\nRobustness (sinew): mean error with 5% outliers + 1% swaps relative to 3D markers; with 20% dropouts "
        "relative to the FACS baseline on 3D markers.\n\n| shot | outliers / 3d | drop20 sinew / FACS 3d |\n|---|---|---|\n";
  for (int si = 0; si < num_shots; ++si) {
    const std::string shot_name = "shot" + std::to_string(si + 1);
    std::map<std::string, const Row*> by;
    for (const Row& r : rows)
      if (r.shot == shot_name) by[r.markers] = &r;
    if (!by.count("3d") || !by.count("outliers") || !by.count("drop20")) continue;
    char line[256];
    std::snprintf(line, sizeof(line), "| %s | %.2f | %.2f |\n", shot_name.c_str(),
                  by["outliers"]->sinew.mean / by["3d"]->sinew.mean,
                  by["drop20"]->sinew.mean / std::min(by["3d"]->facs.mean, by["3d"]->facs_unposed.mean));
    md += line;
  }
  Json doc = MakeJsonDocument("sinew.solver_bench_accuracy", 1);
  doc["scale"] = a.scale;
  doc["face"] = a.face;
  doc["vertices"] = puppet.num_vertices();
  doc["markers"] = M;
  doc["shot_frames"] = sc.shot_frames;
  doc["dataset_frames"] = a.dataset_frames > 0 ? a.dataset_frames : sc.dataset_frames;
  doc["facs_shapes"] = int(posed.shapes.cols());
  FacsBaselineOptions fo;
  doc["facs_options"] = {{"ridge_weight", fo.ridge_weight}, {"smoothness_weight", fo.smoothness_weight},
                         {"marker_loss_scale_mm", fo.marker_loss_scale_mm}};
  doc["rows"] = jrows;
  doc["floors"] = jfloors;
  doc["marker_floors"] = jmarker_floors;
  doc["seconds"] = Since(start);
  WriteJson(JoinPath(a.out, "accuracy.json"), doc);
  WriteFileAtomic(JoinPath(a.out, "accuracy.md"), md);
  std::printf("%s", md.substr(md.find("\nThe rig's floor")).c_str());
  std::printf("wrote %s/accuracy.{json,md} in %.0f s\n", a.out.c_str(), Since(start));
  return 0;
}

int RunTuneFacs(const Args& a) {
  MakeDirectories(a.out);
  PrepareActor(a);
  const std::string puppet_dir = JoinPath(a.out, "puppet"), dataset_dir = DatasetDir(a);
  const Puppet puppet = ReadPuppet(puppet_dir);
  const Actor actor = ReadActor(ActorDir(a));
  FacsRig posed;
  posed.neutral = puppet.neutral;
  posed.shapes = PosedShapes(puppet, dataset_dir, ReportClips(puppet_dir, "train_clips"), int(puppet.facs_shapes.cols()));
  const std::vector<std::string> holdout = ReportClips(puppet_dir, "holdout_clips");
  if (holdout.empty()) SINEW_THROW_INPUT() << puppet_dir << ": the puppet was trained without held-out clips";
  const Eigen::MatrixX3d neutral_markers = actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces);
  const std::vector<std::string> names = actor.markers.Names();
  const int M = int(names.size());
  struct Clip {
    SolveMarkers markers;
    std::vector<Eigen::MatrixX3d> truth;
  };
  std::vector<Clip> clips;
  const DatasetIndex index = ReadDatasetIndex(dataset_dir);
  for (const ClipInfo& c : index.clips) {
    if (!std::count(holdout.begin(), holdout.end(), c.name)) continue;
    const ClipMeshes m = ReadClipMeshes(JoinPath(ClipDir(dataset_dir, c.name), "meshes.npy"), puppet.num_vertices());
    Clip clip;
    Eigen::MatrixXd xyz(m.num_frames, 3 * M);
    for (int f = 0; f < m.num_frames; ++f) {
      clip.truth.push_back(m.Frame(f));
      const Eigen::MatrixX3d p = actor.markers.Evaluate(clip.truth.back(), actor.neutral.faces);
      for (int k = 0; k < M; ++k) xyz.row(f).segment<3>(3 * k) = p.row(k);
    }
    clip.markers = MatchMarkers(puppet, actor.markers, Corrupt(xyz, names, neutral_markers, c.fps, {}, 7 + clips.size()));
    clips.push_back(std::move(clip));
  }
  std::string md = "| α (ridge) | λ (smoothness) | mean (max) mm |\n|---|---|---|\n";
  Json grid = Json::array();
  double best = 1e300, best_alpha = 0, best_lambda = 0;
  for (double alpha : {1e-6, 1e-5, 1e-4, 1e-3, 1e-2}) {
    for (double lambda : {0.0, 0.001, 0.01, 0.1, 1.0}) {
      FacsBaselineOptions o;
      o.ridge_weight = alpha;
      o.smoothness_weight = lambda;
      o.threads = a.threads;
      VertexErrorStats s;
      for (const Clip& c : clips) {
        const FacsSolveResult r = SolveFacsBaseline(posed, c.markers, o);
        s.Merge(MeshVertexErrors(FacsMeshes(posed, r), c.truth, puppet.face_mask));
      }
      char line[128];
      std::snprintf(line, sizeof(line), "| %g | %g | %.4f (%.3f) |\n", alpha, lambda, s.mean_mm(), s.max_mm);
      std::printf("%s", line);
      std::fflush(stdout);
      md += line;
      grid.push_back({{"ridge_weight", alpha}, {"smoothness_weight", lambda}, {"mean_mm", s.mean_mm()}, {"max_mm", s.max_mm}});
      if (s.mean_mm() < best) best = s.mean_mm(), best_alpha = alpha, best_lambda = lambda;
    }
  }
  Json doc = MakeJsonDocument("sinew.solver_bench_tune_facs", 1);
  doc["clips"] = holdout;
  doc["grid"] = grid;
  doc["best"] = {{"ridge_weight", best_alpha}, {"smoothness_weight", best_lambda}, {"mean_mm", best}};
  WriteJson(JoinPath(a.out, "tune_facs.json"), doc);
  WriteFileAtomic(JoinPath(a.out, "tune_facs.md"), md);
  std::printf("best: ridge_weight %g, smoothness_weight %g (%.4f mm) on held-out dataset clips\n", best_alpha,
              best_lambda, best);
  return 0;
}

int RunSpeed(const Args& a) {
  MakeDirectories(a.out);
  PrepareActor(a);
  const Scale sc = ScaleOf(a.scale);
  auto t0 = std::chrono::steady_clock::now();
  const Puppet puppet = ReadPuppet(JoinPath(a.out, "puppet"));
  const double load_s = Since(t0);
  const Actor actor = ReadActor(JoinPath(a.out, "data/actor"));
  const Eigen::MatrixX3d neutral_markers = actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces);
  const std::vector<std::string> names = actor.markers.Names();
  const std::string shot_dir = JoinPath(a.out, "speed_shot");
  PrepareShot(a, actor, neutral_markers, shot_dir, 404, sc.shot_frames);
  const ShotInfo shot = ReadShot(shot_dir);
  const int F = sc.shot_frames, M = int(names.size());
  const SolveMarkers markers = MatchMarkers(
      puppet, actor.markers, Corrupt(HeadSpaceTruthMarkers(shot, F, M), names, neutral_markers, shot.fps, {}, 4040));
  std::fprintf(stderr, "solver_bench: solving %d frames, %d markers, %d vertices, %d strains\n", F, M,
               puppet.num_vertices(), puppet.num_strains());
  SolveOptions so;
  so.threads = a.threads;
  FacsBaselineOptions unused;
  ApplySet(a.sets, &so, &unused);
  t0 = std::chrono::steady_clock::now();
  const SolveResult sr = Solve(puppet, markers, so);
  const double solve_s = Since(t0);
  const double peak_gb = PeakMemoryGb();
  double pose_s = 0, strain_s = 0;
  for (const WindowSolveSummary& w : sr.summary.windows) pose_s += w.pose_time_s, strain_s += w.strain_time_s;
  // Accuracy for reference (not the point of this mode).
  const ClipMeshes truth_meshes = ReadClipMeshes(shot.Path("truth/meshes.npy"), puppet.num_vertices());
  std::vector<Eigen::MatrixX3d> truth(truth_meshes.num_frames);
  for (int f = 0; f < truth_meshes.num_frames; ++f) truth[f] = truth_meshes.Frame(f);
  const VertexErrorStats err = MeshVertexErrors(SinewMeshes(puppet, sr, a.threads), truth, puppet.face_mask);
  const int threads = a.threads > 0 ? a.threads : DefaultThreadCount();
  auto fps = [&](double s) { return s > 0 ? F / s : 0.0; };
  char md[2048];
  std::snprintf(md, sizeof(md),
                "| stage | seconds | frames/s |\n|---|---|---|\n"
                "| puppet load | %.2f | – |\n"
                "| marker filter | %.3f | %.0f |\n"
                "| pseudo-inverse targets | %.2f | %.0f |\n"
                "| pose start (wall, all frames, %d threads) | %.2f | %.0f |\n"
                "| pose step (thread-s over %zu windows) | %.2f | %.0f per thread |\n"
                "| strain step (s, summed over windows) | %.2f | %.0f per thread |\n"
                "| windows (wall, %d threads) | %.2f | %.0f |\n"
                "| **whole solve** (wall) | **%.2f** | **%.1f** |\n\n"
                "%d vertices, %d strains, %d markers, %d frames; %d solve vertices, %d pose "
                "vertices; mean vertex "
                "error %.3f mm (max %.2f); peak resident memory %.2f GB.\n",
                load_s, sr.summary.marker_filter_s, fps(sr.summary.marker_filter_s),
                sr.summary.pseudo_inverse_s, fps(sr.summary.pseudo_inverse_s), threads,
                sr.summary.pose_start_s, fps(sr.summary.pose_start_s), sr.summary.windows.size(),
                pose_s, fps(pose_s), strain_s, fps(strain_s), threads, sr.summary.windows_s,
                fps(sr.summary.windows_s), solve_s, fps(solve_s), puppet.num_vertices(),
                puppet.num_strains(), M, F, sr.summary.solve_vertices, sr.summary.pose_vertices,
                err.mean_mm(), err.max_mm, peak_gb);
  std::printf("%s", md);
  Json doc = MakeJsonDocument("sinew.solver_bench_speed", 1);
  doc["vertices"] = puppet.num_vertices();
  doc["strains"] = puppet.num_strains();
  doc["markers"] = M;
  doc["frames"] = F;
  doc["threads"] = threads;
  doc["seconds"] = {{"puppet_load", load_s},
                    {"marker_filter", sr.summary.marker_filter_s},
                    {"pseudo_inverse", sr.summary.pseudo_inverse_s},
                    {"pose_start", sr.summary.pose_start_s},
                    {"pose_step_thread", pose_s},
                    {"strain_step_thread", strain_s},
                    {"windows", sr.summary.windows_s},
                    {"solve", solve_s}};
  doc["fps"] = fps(solve_s);
  doc["marker_noise_mm"] = sr.summary.marker_filter.noise_mm;
  doc["strain_smoothness_weight"] = sr.summary.strain_smoothness_weight;
  doc["mean_vertex_error_mm"] = err.mean_mm();
  doc["max_vertex_error_mm"] = err.max_mm;
  doc["peak_memory_gb"] = peak_gb;
  WriteJson(JoinPath(a.out, "speed.json"), doc);
  WriteFileAtomic(JoinPath(a.out, "speed.md"), md);
  return 0;
}

int Main(int argc, char** argv) {
  if (argc < 2) return Usage();
  Args a;
  a.mode = argv[1];
  for (int i = 2; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) SINEW_THROW_INPUT() << "solver_bench: " << k << " needs a value";
      return argv[++i];
    };
    if (k == "--out") a.out = value();
    else if (k == "--scale") a.scale = value();
    else if (k == "--face")
      a.face = value();
    else if (k == "--threads") a.threads = std::atoi(value().c_str());
    else if (k == "--ict") a.ict_dir = value();
    else if (k == "--person") a.person = std::strtoull(value().c_str(), nullptr, 10);
    else if (k == "--reuse") a.reuse = true;
    else if (k == "--floors-only") a.floors_only = true;
    else if (k == "--no-floors") a.floors = false;
    else if (k == "--variants") a.variants = value();
    else if (k == "--facs") a.facs = value();
    else if (k == "--set") {
      const std::string v = value();
      const size_t eq = v.find('=');
      if (eq == std::string::npos) SINEW_THROW_INPUT() << "solver_bench: --set expects name=value, got " << v;
      a.sets.push_back({v.substr(0, eq), std::atof(v.substr(eq + 1).c_str())});
    }
    else if (k == "--target-noise") a.target_noise_mm = std::atof(value().c_str());
    else if (k == "--dataset-frames") {
      a.dataset_frames = std::atoi(value().c_str());
      if (a.dataset_frames < 100)
        SINEW_THROW_INPUT() << "solver_bench: --dataset-frames must be at least 100";
    } else
      return Usage();
  }
  if (a.scale.empty()) a.scale = a.mode == "speed" ? "paper" : "small";
  if (a.scale != "demo" && a.scale != "small" && a.scale != "paper") return Usage();
  if (a.face != "template" && a.face != "B" && a.face != "ict") return Usage();
  if (Ict(a) && a.ict_dir.empty()) SINEW_THROW_INPUT() << "solver_bench: --face ict needs --ict DIR (ICT-FaceKit)";
  if (a.face != "template" && a.mode != "accuracy")
    return Usage();  // the speed bench is the template's
  if (a.mode == "speed") return RunSpeed(a);
  if (a.scale == "paper") return Usage();  // accuracy and tune-facs run at demo or small scale
  if (a.mode == "accuracy") return RunAccuracy(a);
  if (a.mode == "tune-facs") return RunTuneFacs(a);
  return Usage();
}

}  // namespace
}  // namespace sinew

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  try {
    return sinew::Main(argc, argv);
  } catch (const sinew::InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
