#pragma once
// Training the puppet from an actor package and its dynamic scans (paper §6, DESIGN §5.4), in
// the paper's order, each stage reporting mean and max vertex error (mm, face mask) on training
// and held-out clips:
//   1. LBS weights W on the simplex (candidate joints per vertex, model/lbs.h FitLbsWeights);
//   2. pose correctives P: ridge regression of the unposed residual W⁻¹(V) − T on
//      R(θ) − R(θ*), per vertex on the features of the joints that influence it (plus a
//      geodesic falloff band);
//   3. strain basis E: per-vertex ridge with the locality penalty λ (dist(v, curve_i)/radius)²,
//      alternating with per-frame ridge refinement of γ_t towards the measured strains;
//   4. one strain autoencoder per partition, validated on the held-out clips;
//   5. the jaw RBF χ on (controls → jaw_transform);
//   6. the PCA pseudo-inverse prior (§5.5) and the FACS-baseline shapes (§5.9).
// Clips are streamed one at a time (chunks of frames, float32 meshes); normal equations are
// accumulated, so memory is O(N S) and never O(frames × N) in doubles.

#include <string>
#include <vector>

#include "core/json.h"
#include "model/autoencoder.h"
#include "model/jaw_rbf.h"
#include "model/puppet.h"

namespace sinew {

struct TrainOptions {
  std::string actor_dir;    // actor package (actor.json)
  std::string dataset_dir;  // dataset (dataset.json)
  std::string out_dir;      // puppet directory written by RunTrain
  // Clips held out for validation and the report, spread evenly over the clip list (never the
  // first clip, usually the range of motion). 0: none (held-out errors are then absent).
  int holdout_clips = 2;
  // Worker threads (0: all cores). Results do not depend on it.
  int num_threads = 0;
  // Frames per processing chunk (memory: chunk × 3N doubles).
  int chunk_frames = 64;
  // Training-set errors are measured on at most this many evenly strided frames.
  int report_max_frames = 600;

  // Stage 1. At most this many evenly strided training frames are held for the LBS fit.
  int lbs_max_frames = 300;
  double lbs_ridge = 1e-6;
  // Jaw candidates: vertices below the eye centres whose jaw-only least-squares weight is at
  // least this (the data says the jaw moves them).
  double jaw_candidate_min_weight = 0.05;
  // Eye candidates: vertices within this distance of an eye centre (mm).
  double eye_candidate_radius_mm = 16.0;

  // Stage 2. Ridge on standardised features (× number of frames); band width (mm, geodesic)
  // over which the correctives fade out beyond the jaw/eye-influenced vertices.
  double pose_ridge = 1e-2;
  double pose_band_mm = 10.0;

  // Stage 3. Penalty on E_{v,i}: ḡ (ridge + locality_weight (dist(v, curve_i) / radius)²),
  // ḡ = trace(ΓᵀΓ) / S; entries beyond locality_cutoff × radius are zero. The penalty grows
  // with the distance from the curve over the whole radius, so a small radius also damps E near
  // the curve. 1000 mm, in effect no locality on a face: on the real-face world (ICT) E's span
  // of held-out expressions, and the solve, improve monotonically with the radius
  // (80 / 200 / 400 / 1000 mm: solve 0.207 / 0.200 / 0.178 / 0.143 mm; docs/model.md).
  double strain_ridge = 1e-4;
  double locality_weight = 1.0;
  double locality_radius_mm = 1000.0;
  double locality_cutoff = 3.0;
  // Number of E solves: the first against the measured strains, each next one after a per-frame
  // refinement γ_t = argmin ‖E γ − y_t‖² + μ ‖γ − γ̂_t‖², μ = strain_refine_weight × trace(EᵀE)/S.
  // 10 solves at 0.01 fit the training's held-out clips best through the autoencoders with the
  // pose free (fit-mesh, what a solve inherits): 0.024 mm mean on the demo actor against 0.035
  // with 3 at 0.1, the refined strains then 18% (relative) from the measured ones instead of 7%,
  // and the rig driven by the measured strains themselves 0.063 mm instead of 0.045
  // (docs/model.md, "Fine-tuning the strains").
  int strain_alternations = 10;
  double strain_refine_weight = 0.01;

  // Stage 4. The latent width of each partition's network as a fraction of its muscles (the
  // paper's "about two times smaller"; autoencoder.layout.latent_size, when set, wins).
  AutoencoderTrainOptions autoencoder;
  double ae_latent_fraction = 0.5;
  // How the trained puppet maps γ to E (Puppet::strain_mapping). Linear: on the real-face world
  // the autoencoders in M(θ, γ) cost 2.3× the error of E alone (docs/model.md, "Strain mapping").
  StrainMapping strain_mapping = StrainMapping::kLinear;
  // Stage 5 (at most rbf_max_samples evenly strided training frames).
  JawRbfOptions jaw_rbf;
  int rbf_max_samples = 1500;

  // A character trained on its actor's strains (issue 25, docs/character.md): each clip's strains
  // are read from clips/<clip>/strains.npy (F x S float32, muscle order) instead of being measured
  // on the clip's meshes with the actor package's curves.
  bool given_strains = false;
  // When set, stage 4 keeps this puppet's autoencoders unchanged instead of training its own (a
  // character shares its actor's, paper Fig. S4); its muscles must be this actor's, by name.
  std::string autoencoder_puppet_dir;

  // Stage 6.
  int prior_rank = 80;
  int prior_max_frames = 1000;
  int facs_shapes = 200;

  void Check() const;  // Throws InputError naming the bad field.
};

// Vertex errors (mm) over face-mask vertices and frames.
struct VertexErrorStats {
  double sum_mm = 0.0, max_mm = 0.0;
  long count = 0;
  void Add(double e) {
    sum_mm += e;
    max_mm = e > max_mm ? e : max_mm;
    ++count;
  }
  void Merge(const VertexErrorStats& o) {
    sum_mm += o.sum_mm;
    max_mm = o.max_mm > max_mm ? o.max_mm : max_mm;
    count += o.count;
  }
  double mean_mm() const { return count > 0 ? sum_mm / count : 0.0; }
};

struct StageReport {
  std::string name;
  VertexErrorStats train, holdout;
  double seconds = 0.0;
};

struct TrainSummary {
  std::vector<StageReport> stages;
  int train_frames = 0, holdout_frames = 0;
  std::vector<std::string> train_clips, holdout_clips;
  double seconds = 0.0;
  // The whole train_report.json document (stages, AE, RBF, prior, timings).
  Json report;
  const StageReport* Find(const std::string& name) const;
};

// Trains a puppet in memory (reads the actor and dataset; validates them before work).
TrainSummary TrainPuppet(const TrainOptions& options, Puppet* puppet);
// TrainPuppet, then writes the puppet and train_report.json into options.out_dir (staged:
// the directory appears only when complete).
TrainSummary RunTrain(const TrainOptions& options);

}  // namespace sinew
