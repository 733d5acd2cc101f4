#pragma once
// The strain autoencoder (§5.4, DESIGN §5.3): one network per partition of the strain vector
// (upper muscles conditioned on the eye angles, lower muscles on the jaw controls).
//
//   x = γ ⊘ σ_γ,  ĉ = (c − c̄) ⊘ σ_c                      (per-muscle / per-input normalisation)
//   h1 = celu(W1 [x; ĉ] + b1),  h2 = celu(W2 h1 + b2),  z = tanh(W3 h2 + b3)     (encoder)
//   h4 = celu(W4 z + b4),       h5 = celu(W5 h4 + b5),  y = W6 h5 + b6            (decoder)
//   AE(γ, c) = σ_γ ⊙ y,   AE'(γ, c) = AE(γ, c) − AE(0, c)                      (§6, §A.4)
//
// celu(x) = x for x > 0, exp(x) − 1 otherwise (α = 1). The conditioning enters the encoder only
// ("part of the input but not of the output", §5.4). AE'(0, c) is exactly 0 for every c: both
// passes run through the same code on same-shaped inputs and are subtracted.
//
// Default widths for a partition of n muscles (the paper gives only "three encoding and three
// decoding layers" and a latent "about two times smaller"): encoder n → 3n/4 → latent ⌈n/2⌉,
// decoder 3n/4 → n → n. Widths shrink monotonically towards the bottleneck so the projection is
// lossy; the first layer keeps width n so the network can separate the muscles before mixing.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace sinew {

struct AutoencoderLayout {
  // Hidden widths of encoder layers 1–2; empty: {n, ⌈3n/4⌉}.
  std::vector<int> encoder_hidden;
  // Latent width (encoder layer 3, tanh); 0: ⌈n/2⌉.
  int latent_size = 0;
  // Hidden widths of decoder layers 1–2; empty: {⌈3n/4⌉, n}.
  std::vector<int> decoder_hidden;

  void Check() const;  // Throws InputError naming the bad field.
};

struct AutoencoderTrainOptions {
  AutoencoderLayout layout;
  // Adam (Kingma & Ba 2015).
  double learning_rate = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-8;
  int epochs = 200;
  int batch_size = 64;
  // Decoupled weight decay (AdamW), per step: w -= learning_rate × weight_decay × w. 0: off.
  double weight_decay = 0.0;
  // Denoising: Gaussian noise with this standard deviation in units of each muscle's training
  // std is added to the inputs (the loss compares with the clean strains).
  double noise_std = 0.1;
  // Fraction of muscles zeroed (set to neutral) at random in each noisy input; 0: off.
  double mask_fraction = 0.0;
  // Mirrored-pair augmentation: (left, right) input indices of mirrored muscles. In a fraction
  // pair_fraction of the noisy inputs one muscle of a random pair is scaled by U(−0.5, 0.5) (its
  // partner keeps its value); the target stays the clean vector, so the network learns to restore
  // the partner from the rest of the face. Empty pairs or 0: off.
  std::vector<std::pair<int, int>> mirror_pairs;
  double pair_fraction = 0.5;
  // Early stopping: training ends when the validation RMSE has not improved for this many
  // epochs (with a validation set; 0: run all epochs).
  int early_stopping_patience = 50;
  // Learning rate multiplied by this factor after every epoch (1: constant).
  double learning_rate_decay = 1.0;
  // Keep the weights of the epoch with the lowest validation RMSE (when a validation set exists).
  bool keep_best_validation = true;
  // Per-epoch RMSE on at most this many training samples (evenly strided); 0: all.
  int max_monitor_samples = 2000;
  // Run the training passes in float32 (Eigen's float GEMMs are about twice as fast); master
  // weights, Adam state, the stored network and every other evaluation stay double.
  bool float32_training = true;
  // Floor on per-muscle std, relative to the median std, so a muscle that never moves does not
  // blow up its normalised inputs.
  double min_std_fraction = 1e-3;
  // Weight initialisation and shuffling.
  uint64_t seed = 1;

  void Check() const;  // Throws InputError naming the bad field.
};

struct AutoencoderTrainSummary {
  // Per epoch, strain units, clean inputs through AE': train (monitor subset) and validation.
  std::vector<double> train_rmse;
  std::vector<double> validation_rmse;  // empty without a validation set
  int best_epoch = -1;                  // epoch whose weights were kept (0-based)
  double final_train_rmse = 0.0;
  double final_validation_rmse = 0.0;
  double seconds = 0.0;
};

class StrainAutoencoder;

// Plausibility of an AE' on strain vectors (§5.4): plausible vectors should come back nearly
// unchanged; implausible ones should move towards the manifold of seen strains. The manifold is
// represented by a reference set of strain vectors (training and held-out samples); the distance
// of a vector to it is the Euclidean distance (normalised units, γ ⊘ σ_γ) to the nearest
// reference sample.
struct PlausibilityOptions {
  // Evaluate on at most this many evenly strided rows of the evaluation set.
  int max_samples = 400;
  // Noise: isotropic Gaussian with std noise_fraction × the RMS strain of the evaluation set.
  double noise_fraction = 0.5;
  // One-of-a-pair: the pair with the largest min(|γ_i|, |γ_j|) has its second muscle set to 0,
  // when that minimum exceeds min_pair_fraction × RMS strain.
  double min_pair_fraction = 0.1;
  uint64_t seed = 1;
};

struct PlausibilityStats {
  int samples = 0;
  // |AE'(v) − v| / |v| (strain units), mean and median.
  double mean_relative_change = 0.0;
  double median_relative_change = 0.0;
  // Implausible inputs ṽ made from a plausible g: |AE'(ṽ) − g| / |ṽ − g| (< 1: moved back towards
  // its source), and d(AE'(ṽ)) / d(ṽ) with d the distance to the nearest reference sample (< 1:
  // moved towards the manifold); means, and the fraction of inputs with d(AE'(ṽ)) < d(ṽ).
  double mean_source_distance_ratio = 0.0;
  double mean_manifold_distance_ratio = 0.0;
  double fraction_moved_closer = 0.0;
};

struct AutoencoderPlausibility {
  PlausibilityStats plausible, noise, one_of_pair;
  double noise_std = 0.0;  // strain units
  double strain_rms = 0.0;
};

// gammas K x n, conds K x c: the plausible vectors (usually held out); reference R x n; pairs:
// mirrored input indices. Deterministic for options.seed.
AutoencoderPlausibility EvaluatePlausibility(const StrainAutoencoder& ae,
                                             const Eigen::MatrixXd& gammas,
                                             const Eigen::MatrixXd& conds,
                                             const Eigen::MatrixXd& reference,
                                             const std::vector<std::pair<int, int>>& pairs,
                                             const PlausibilityOptions& options);

class StrainAutoencoder {
 public:
  StrainAutoencoder() = default;

  // A randomly initialised network (He/Glorot uniform, zero biases) with unit normalisation;
  // Train() initialises its own. Deterministic for a seed.
  static StrainAutoencoder Initialize(const AutoencoderLayout& layout,
                                      int input_size,
                                      int conditioning_size,
                                      uint64_t seed);

  int input_size() const { return input_size_; }
  int conditioning_size() const { return conditioning_size_; }
  int latent_size() const;
  bool empty() const { return layers_.empty(); }
  // Layer widths from input [n + c] to output n (7 entries).
  std::vector<int> LayerSizes() const;

  // AE'(γ, c) = AE(γ, c) − AE(0, c); gamma n, cond c. Project(0, c) == 0 exactly.
  Eigen::VectorXd Project(const Eigen::VectorXd& gamma, const Eigen::VectorXd& cond) const;
  // Rows are samples: gammas K x n, conds K x c (c = 0: K x 0). Returns K x n.
  Eigen::MatrixXd ProjectBatch(const Eigen::MatrixXd& gammas, const Eigen::MatrixXd& conds) const;
  // AE without the neutral correction (for diagnostics).
  Eigen::VectorXd Reconstruct(const Eigen::VectorXd& gamma, const Eigen::VectorXd& cond) const;
  // ∂AE'/∂γ, n x n, by back-propagating the forward pass (closed form).
  Eigen::MatrixXd JacobianGamma(const Eigen::VectorXd& gamma, const Eigen::VectorXd& cond) const;
  // ∂AE'/∂γ as the product left · right of its two halves meeting at the narrowest layer (the
  // latent, width l): left n × l, right l × n, in float. Fewer multiply-adds than the n × n
  // Jacobian, and Gauss–Newton matrices AᵀGA built through the latent layer cost less again
  // (StrainFrameCost in single precision).
  void JacobianGammaFactors(const Eigen::VectorXd& gamma,
                            const Eigen::VectorXd& cond,
                            Eigen::MatrixXf* left,
                            Eigen::MatrixXf* right) const;
  // vᵀ ∂AE'/∂γ (n) for a vector v (n) by one forward and one backward pass: the gradient of
  // vᵀAE' without the n × n Jacobian (a few matrix-vector products instead of matrix products).
  Eigen::VectorXd VectorJacobianGamma(const Eigen::VectorXd& gamma,
                                      const Eigen::VectorXd& cond,
                                      const Eigen::VectorXd& v) const;
  // ∂AE'/∂c, n x c (includes the dependence of AE(0, c) on c).
  Eigen::MatrixXd JacobianConditioning(const Eigen::VectorXd& gamma,
                                       const Eigen::VectorXd& cond) const;

  // Trains a fresh network (§5.4, §6): gammas K x n, conds K x c; validation may have 0 rows.
  // Throws InputError on mismatched shapes, non-finite values or an empty training set.
  AutoencoderTrainSummary Train(const AutoencoderTrainOptions& options,
                                const Eigen::MatrixXd& gammas,
                                const Eigen::MatrixXd& conds,
                                const Eigen::MatrixXd& val_gammas,
                                const Eigen::MatrixXd& val_conds);

  // The training loss (1 / (K n)) Σ ‖AE'_norm(noisy) − clean_norm‖² in normalised units (x = γ ⊘
  // σ_γ) on given noisy/clean strains (K x n) and conds, and optionally its gradient with respect
  // to GetParameters(). Exposed for gradient checks.
  double TrainingLoss(const Eigen::MatrixXd& noisy_gammas,
                      const Eigen::MatrixXd& clean_gammas,
                      const Eigen::MatrixXd& conds,
                      Eigen::VectorXd* gradient) const;
  // All weights and biases, layer by layer (W column-major, then b).
  int num_parameters() const;
  Eigen::VectorXd GetParameters() const;
  void SetParameters(const Eigen::VectorXd& params);

  const Eigen::VectorXd& gamma_scale() const { return gamma_scale_; }
  const Eigen::VectorXd& cond_offset() const { return cond_offset_; }
  const Eigen::VectorXd& cond_scale() const { return cond_scale_; }
  // Sets the normalisation (all scales > 0); sizes must match.
  void SetNormalization(const Eigen::VectorXd& gamma_scale,
                        const Eigen::VectorXd& cond_offset,
                        const Eigen::VectorXd& cond_scale);

  // Files in `dir`: <prefix>.json (format "sinew.strain_autoencoder", version 1: sizes,
  // activations, file names), <prefix>_w<k>.npy (out x in) and <prefix>_b<k>.npy (out) for the
  // six layers k = 0..5, <prefix>_gamma_scale.npy (n), <prefix>_cond_offset.npy and
  // <prefix>_cond_scale.npy (c); float64, so a round trip is bit-exact.
  void Save(const std::string& dir, const std::string& prefix) const;
  // Throws InputError naming the file on a bad format, shape or value.
  static StrainAutoencoder Load(const std::string& dir, const std::string& prefix);

  struct Layer {
    Eigen::MatrixXd weight;  // out x in
    Eigen::VectorXd bias;    // out
  };
  const std::vector<Layer>& layers() const { return layers_; }

 private:
  // Jacobian of the normalised network output y w.r.t. its full input [x; ĉ], n x (n + c).
  Eigen::MatrixXd InputJacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& c_norm) const;
  Eigen::MatrixXd NormalizeConds(const Eigen::MatrixXd& conds_rows) const;  // returns c x K
  void CheckInputs(const Eigen::VectorXd& gamma, const Eigen::VectorXd& cond) const;

  int input_size_ = 0;
  int conditioning_size_ = 0;
  std::vector<Layer> layers_;
  Eigen::VectorXd gamma_scale_;  // n, σ_γ
  Eigen::VectorXd cond_offset_;  // c, c̄
  Eigen::VectorXd cond_scale_;   // c, σ_c
};

}  // namespace sinew
