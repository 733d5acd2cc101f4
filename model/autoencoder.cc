#include "model/autoencoder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <type_traits>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/npy.h"
#include "core/random.h"

namespace sinew {

namespace {

constexpr int kNumLayers = 6;
constexpr int kLatentLayer = 2;
constexpr const char* kFormat = "sinew.strain_autoencoder";
const char* const kActivations[kNumLayers] = {"celu", "celu", "tanh", "celu", "celu", "linear"};

enum class Activation { kCelu, kTanh, kLinear };
Activation LayerActivation(int k) {
  if (k == kLatentLayer) return Activation::kTanh;
  if (k == kNumLayers - 1) return Activation::kLinear;
  return Activation::kCelu;
}

// Derivative of the activation written in terms of its output a: celu' = 1 (a > 0) or a + 1,
// tanh' = 1 − a².
Eigen::MatrixXd ActivationDerivative(Activation act, const Eigen::MatrixXd& a) {
  switch (act) {
    case Activation::kCelu:
      return (a.array() > 0.0).select(1.0, a.array() + 1.0).matrix();
    case Activation::kTanh:
      return (1.0 - a.array().square()).matrix();
    case Activation::kLinear:
      break;
  }
  return Eigen::MatrixXd::Ones(a.rows(), a.cols());
}

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

std::vector<int> ResolveSizes(const AutoencoderLayout& layout, int n, int c) {
  const std::vector<int> enc = layout.encoder_hidden.empty()
                                   ? std::vector<int>{n, CeilDiv(3 * n, 4)}
                                   : layout.encoder_hidden;
  const std::vector<int> dec = layout.decoder_hidden.empty()
                                   ? std::vector<int>{CeilDiv(3 * n, 4), n}
                                   : layout.decoder_hidden;
  const int latent = layout.latent_size > 0 ? layout.latent_size : CeilDiv(n, 2);
  return {n + c, enc[0], enc[1], latent, dec[0], dec[1], n};
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

namespace {

template <typename S>
using Mat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <typename S>
using Vec = Eigen::Matrix<S, Eigen::Dynamic, 1>;

// Weights (out x in) and biases of the six layers in scalar type S.
template <typename S>
struct Net {
  std::vector<Mat<S>> w;
  std::vector<Vec<S>> b;
};

template <typename S>
Net<S> ToNet(const std::vector<StrainAutoencoder::Layer>& layers) {
  Net<S> net;
  for (const StrainAutoencoder::Layer& l : layers) {
    net.w.push_back(l.weight.cast<S>());
    net.b.push_back(l.bias.cast<S>());
  }
  return net;
}

// Layer k's weights and biases, of a Net or of the autoencoder's own layers (double: evaluation
// reads them in place rather than copying the network on every call).
template <typename S>
const Mat<S>& Weight(const Net<S>& net, int k) {
  return net.w[k];
}
template <typename S>
const Vec<S>& Bias(const Net<S>& net, int k) {
  return net.b[k];
}
const Eigen::MatrixXd& Weight(const std::vector<StrainAutoencoder::Layer>& layers, int k) {
  return layers[k].weight;
}
const Eigen::VectorXd& Bias(const std::vector<StrainAutoencoder::Layer>& layers, int k) {
  return layers[k].bias;
}

// a[0] = input [x; ĉ] ((n + c) x K), a[k + 1] = activation of layer k.
template <typename S, typename N>
void ForwardPass(const N& net, Mat<S> input, std::vector<Mat<S>>* a) {
  a->resize(kNumLayers + 1);
  (*a)[0] = std::move(input);
  for (int k = 0; k < kNumLayers; ++k) {
    Mat<S>& out = (*a)[k + 1];
    out.noalias() = Weight(net, k) * (*a)[k];
    out.colwise() += Bias(net, k);
    switch (LayerActivation(k)) {
      case Activation::kCelu:  // exp(min(v, 0)) − 1 on the negative side, vectorised
        out = (out.array() > S(0)).select(out.array(), out.array().min(S(0)).exp() - S(1)).matrix();
        break;
      case Activation::kTanh:
        out = out.array().tanh().matrix();
        break;
      case Activation::kLinear:
        break;
    }
  }
}

// The input Jacobian of a pass p (ForwardPass of one column), J = W5 D5 W4 … D1 W0 (D_k the
// activation derivative at p[k], layer k − 1's output), as left · right, the two halves taken
// from both ends towards the narrowest activation (the latent): two thin products instead of a
// chain as wide as the input (about 0.6× the multiply-adds with the outer product). `first`
// stands for W0 and `last` for W5 (either may carry a scaling or only some of W0's columns).
template <typename S>
void JacobianHalves(const std::vector<StrainAutoencoder::Layer>& layers,
                    const std::vector<Eigen::MatrixXd>& p,
                    Mat<S> first,
                    Mat<S> last,
                    Mat<S>* left,
                    Mat<S>* right) {
  int split = 1;
  for (int k = 2; k < kNumLayers; ++k)
    if (p[k].rows() < p[split].rows()) split = k;
  auto derivative = [&](int k) {
    return Eigen::Matrix<S, Eigen::Dynamic, 1>(
        ActivationDerivative(LayerActivation(k - 1), p[k]).col(0).cast<S>());
  };
  for (int k = 1; k < split; ++k)
    first = layers[k].weight.cast<S>() * (derivative(k).asDiagonal() * first);
  *right = derivative(split).asDiagonal() * first;
  for (int k = kNumLayers - 1; k > split; --k)
    last = (last * derivative(k).asDiagonal()) * layers[k - 1].weight.cast<S>();
  *left = std::move(last);
}

// Back-propagates dL/dy (n x K) through a pass; writes parameter gradients into *grads.
template <typename S>
void BackwardPass(const Net<S>& net,
                  const std::vector<Mat<S>>& a,
                  const Mat<S>& dy,
                  Net<S>* grads) {
  grads->w.resize(kNumLayers);
  grads->b.resize(kNumLayers);
  Mat<S> delta = dy;  // dL/d(pre-activation) of layer k
  for (int k = kNumLayers - 1; k >= 0; --k) {
    grads->w[k].noalias() = delta * a[k].transpose();
    grads->b[k] = delta.rowwise().sum();
    if (k == 0) break;
    Mat<S> da = net.w[k].transpose() * delta;
    // Activation derivative from the output a: celu' = 1 (a > 0) or a + 1; tanh' = 1 − a².
    if (LayerActivation(k - 1) == Activation::kTanh) {
      delta = da.cwiseProduct((S(1) - a[k].array().square()).matrix());
    } else {
      delta = da.cwiseProduct((a[k].array() > S(0)).select(S(1), a[k].array() + S(1)).matrix());
    }
  }
}

// Loss (1 / (K n)) Σ ‖y(x_noisy, ĉ) − y(0, ĉ) − x_clean‖² and its gradient: both passes run as one
// batch of 2K columns [noisy | zero].
template <typename S>
S LossAndGradient(const Net<S>& net,
                  const Mat<S>& x_noisy,
                  const Mat<S>& x_clean,
                  const Mat<S>& c,
                  Net<S>* grads) {
  const int n = static_cast<int>(x_noisy.rows()), k = static_cast<int>(x_noisy.cols());
  Mat<S> input(n + c.rows(), 2 * k);
  input.topLeftCorner(n, k) = x_noisy;
  input.topRightCorner(n, k).setZero();
  input.bottomLeftCorner(c.rows(), k) = c;
  input.bottomRightCorner(c.rows(), k) = c;
  std::vector<Mat<S>> a;
  ForwardPass(net, std::move(input), &a);
  const Mat<S>& y = a[kNumLayers];
  const Mat<S> r = y.leftCols(k) - y.rightCols(k) - x_clean;
  const S scale = S(1) / static_cast<S>(r.size());
  if (grads) {
    Mat<S> dy(n, 2 * k);
    dy.leftCols(k) = (S(2) * scale) * r;
    dy.rightCols(k) = (S(-2) * scale) * r;
    BackwardPass(net, a, dy, grads);
  }
  return r.squaredNorm() * scale;
}

}  // namespace

void AutoencoderLayout::Check() const {
  if (!encoder_hidden.empty() && encoder_hidden.size() != 2) {
    SINEW_THROW_INPUT() << "autoencoder layout: encoder_hidden must have 2 widths (or none), got "
                        << encoder_hidden.size();
  }
  if (!decoder_hidden.empty() && decoder_hidden.size() != 2) {
    SINEW_THROW_INPUT() << "autoencoder layout: decoder_hidden must have 2 widths (or none), got "
                        << decoder_hidden.size();
  }
  for (int w : encoder_hidden) {
    if (w < 1) SINEW_THROW_INPUT() << "autoencoder layout: encoder_hidden widths must be >= 1";
  }
  for (int w : decoder_hidden) {
    if (w < 1) SINEW_THROW_INPUT() << "autoencoder layout: decoder_hidden widths must be >= 1";
  }
  if (latent_size < 0) SINEW_THROW_INPUT() << "autoencoder layout: latent_size must be >= 0";
}

void AutoencoderTrainOptions::Check() const {
  layout.Check();
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(learning_rate)) SINEW_THROW_INPUT() << "autoencoder: learning_rate must be > 0";
  if (!(beta1 >= 0.0 && beta1 < 1.0)) SINEW_THROW_INPUT() << "autoencoder: beta1 must be in [0, 1)";
  if (!(beta2 >= 0.0 && beta2 < 1.0)) SINEW_THROW_INPUT() << "autoencoder: beta2 must be in [0, 1)";
  if (!positive(epsilon)) SINEW_THROW_INPUT() << "autoencoder: epsilon must be > 0";
  if (epochs < 0) SINEW_THROW_INPUT() << "autoencoder: epochs must be >= 0";
  if (batch_size < 1) SINEW_THROW_INPUT() << "autoencoder: batch_size must be >= 1";
  if (!(weight_decay >= 0.0)) SINEW_THROW_INPUT() << "autoencoder: weight_decay must be >= 0";
  if (!(noise_std >= 0.0) || !std::isfinite(noise_std)) {
    SINEW_THROW_INPUT() << "autoencoder: noise_std must be >= 0";
  }
  if (!(mask_fraction >= 0.0 && mask_fraction < 1.0)) {
    SINEW_THROW_INPUT() << "autoencoder: mask_fraction must be in [0, 1)";
  }
  if (!(pair_fraction >= 0.0 && pair_fraction <= 1.0)) {
    SINEW_THROW_INPUT() << "autoencoder: pair_fraction must be in [0, 1]";
  }
  for (const auto& pr : mirror_pairs) {
    if (pr.first < 0 || pr.second < 0 || pr.first == pr.second) {
      SINEW_THROW_INPUT() << "autoencoder: mirror_pairs need two distinct non-negative indices";
    }
  }
  if (early_stopping_patience < 0)
    SINEW_THROW_INPUT() << "autoencoder: early_stopping_patience must be >= 0";
  if (!positive(learning_rate_decay))
    SINEW_THROW_INPUT() << "autoencoder: learning_rate_decay must be > 0";
  if (max_monitor_samples < 0)
    SINEW_THROW_INPUT() << "autoencoder: max_monitor_samples must be >= 0";
  if (!(min_std_fraction >= 0.0))
    SINEW_THROW_INPUT() << "autoencoder: min_std_fraction must be >= 0";
}

StrainAutoencoder StrainAutoencoder::Initialize(const AutoencoderLayout& layout,
                                                int input_size,
                                                int conditioning_size,
                                                uint64_t seed) {
  layout.Check();
  if (input_size < 1) SINEW_THROW_INPUT() << "autoencoder: input_size must be >= 1";
  if (conditioning_size < 0) SINEW_THROW_INPUT() << "autoencoder: conditioning_size must be >= 0";
  StrainAutoencoder ae;
  ae.input_size_ = input_size;
  ae.conditioning_size_ = conditioning_size;
  const std::vector<int> sizes = ResolveSizes(layout, input_size, conditioning_size);
  Random random(seed);
  for (int k = 0; k < kNumLayers; ++k) {
    Layer layer;
    const int in = sizes[k], out = sizes[k + 1];
    // Glorot uniform.
    const double limit = std::sqrt(6.0 / (in + out));
    layer.weight.resize(out, in);
    for (int j = 0; j < in; ++j) {
      for (int i = 0; i < out; ++i) layer.weight(i, j) = random.Uniform(-limit, limit);
    }
    layer.bias = Eigen::VectorXd::Zero(out);
    ae.layers_.push_back(std::move(layer));
  }
  ae.gamma_scale_ = Eigen::VectorXd::Ones(input_size);
  ae.cond_offset_ = Eigen::VectorXd::Zero(conditioning_size);
  ae.cond_scale_ = Eigen::VectorXd::Ones(conditioning_size);
  return ae;
}

int StrainAutoencoder::latent_size() const {
  return empty() ? 0 : static_cast<int>(layers_[kLatentLayer].bias.size());
}

std::vector<int> StrainAutoencoder::LayerSizes() const {
  std::vector<int> sizes;
  if (empty()) return sizes;
  sizes.push_back(static_cast<int>(layers_[0].weight.cols()));
  for (const Layer& l : layers_) sizes.push_back(static_cast<int>(l.bias.size()));
  return sizes;
}

void StrainAutoencoder::SetNormalization(const Eigen::VectorXd& gamma_scale,
                                         const Eigen::VectorXd& cond_offset,
                                         const Eigen::VectorXd& cond_scale) {
  if (gamma_scale.size() != input_size_ || cond_offset.size() != conditioning_size_ ||
      cond_scale.size() != conditioning_size_) {
    SINEW_THROW_INPUT() << "autoencoder: normalisation sizes " << gamma_scale.size() << ", "
                        << cond_offset.size() << ", " << cond_scale.size() << " do not match "
                        << input_size_ << " inputs and " << conditioning_size_ << " conditions";
  }
  if (!gamma_scale.allFinite() || !cond_offset.allFinite() || !cond_scale.allFinite() ||
      (gamma_scale.size() > 0 && !(gamma_scale.minCoeff() > 0.0)) ||
      (cond_scale.size() > 0 && !(cond_scale.minCoeff() > 0.0))) {
    SINEW_THROW_INPUT() << "autoencoder: normalisation scales must be finite and > 0";
  }
  gamma_scale_ = gamma_scale;
  cond_offset_ = cond_offset;
  cond_scale_ = cond_scale;
}

Eigen::MatrixXd StrainAutoencoder::NormalizeConds(const Eigen::MatrixXd& conds_rows) const {
  Eigen::MatrixXd c = conds_rows.transpose();
  c.colwise() -= cond_offset_;
  return cond_scale_.cwiseInverse().asDiagonal() * c;
}

void StrainAutoencoder::CheckInputs(const Eigen::VectorXd& gamma,
                                    const Eigen::VectorXd& cond) const {
  SINEW_CHECK(!empty()) << "autoencoder not trained";
  if (gamma.size() != input_size_ || cond.size() != conditioning_size_) {
    SINEW_THROW_INPUT() << "autoencoder: expected " << input_size_ << " strains and "
                        << conditioning_size_ << " conditions, got " << gamma.size() << " and "
                        << cond.size();
  }
}

Eigen::VectorXd StrainAutoencoder::Project(const Eigen::VectorXd& gamma,
                                           const Eigen::VectorXd& cond) const {
  CheckInputs(gamma, cond);
  return ProjectBatch(gamma.transpose(), cond.transpose()).row(0).transpose();
}

Eigen::MatrixXd StrainAutoencoder::ProjectBatch(const Eigen::MatrixXd& gammas,
                                                const Eigen::MatrixXd& conds) const {
  SINEW_CHECK(!empty()) << "autoencoder not trained";
  if (gammas.cols() != input_size_ || conds.cols() != conditioning_size_ ||
      conds.rows() != gammas.rows()) {
    SINEW_THROW_INPUT() << "autoencoder: expected K x " << input_size_ << " strains and K x "
                        << conditioning_size_ << " conditions, got " << gammas.rows() << " x "
                        << gammas.cols() << " and " << conds.rows() << " x " << conds.cols();
  }
  const Eigen::MatrixXd x = gamma_scale_.cwiseInverse().asDiagonal() * gammas.transpose();
  const Eigen::MatrixXd c = NormalizeConds(conds);
  const std::vector<Layer>& net = layers_;
  std::vector<Eigen::MatrixXd> p, p0;
  Eigen::MatrixXd input(input_size_ + conditioning_size_, x.cols());
  input << x, c;
  ForwardPass(net, input, &p);
  input.topRows(input_size_).setZero();
  ForwardPass(net, input, &p0);
  // Same code, same shapes: columns with γ = 0 give bit-identical outputs, so their difference
  // is exactly 0.
  const Eigen::MatrixXd y = p[kNumLayers] - p0[kNumLayers];
  return (gamma_scale_.asDiagonal() * y).transpose();
}

Eigen::VectorXd StrainAutoencoder::Reconstruct(const Eigen::VectorXd& gamma,
                                               const Eigen::VectorXd& cond) const {
  CheckInputs(gamma, cond);
  Eigen::MatrixXd input(input_size_ + conditioning_size_, 1);
  input << gamma.cwiseQuotient(gamma_scale_), NormalizeConds(cond.transpose());
  std::vector<Eigen::MatrixXd> p;
  ForwardPass<double>(layers_, input, &p);
  return gamma_scale_.cwiseProduct(p[kNumLayers].col(0));
}

Eigen::MatrixXd StrainAutoencoder::InputJacobian(const Eigen::VectorXd& x,
                                                 const Eigen::VectorXd& c_norm) const {
  Eigen::MatrixXd input(input_size_ + conditioning_size_, 1);
  input << x, c_norm;
  std::vector<Eigen::MatrixXd> p;
  ForwardPass<double>(layers_, input, &p);
  Eigen::MatrixXd left, right;
  JacobianHalves<double>(layers_, p, layers_[0].weight, layers_[kNumLayers - 1].weight, &left,
                         &right);
  return left * right;  // n x (n + c), of the normalised output y
}

Eigen::MatrixXd StrainAutoencoder::JacobianGamma(const Eigen::VectorXd& gamma,
                                                 const Eigen::VectorXd& cond) const {
  CheckInputs(gamma, cond);
  const Eigen::MatrixXd jac =
      InputJacobian(gamma.cwiseQuotient(gamma_scale_), NormalizeConds(cond.transpose()).col(0));
  // AE(0, c) does not depend on γ.
  return gamma_scale_.asDiagonal() * jac.leftCols(input_size_) *
         gamma_scale_.cwiseInverse().asDiagonal();
}

void StrainAutoencoder::JacobianGammaFactors(const Eigen::VectorXd& gamma,
                                             const Eigen::VectorXd& cond,
                                             Eigen::MatrixXf* left,
                                             Eigen::MatrixXf* right) const {
  CheckInputs(gamma, cond);
  Eigen::MatrixXd input(input_size_ + conditioning_size_, 1);
  input << gamma.cwiseQuotient(gamma_scale_), NormalizeConds(cond.transpose());
  std::vector<Eigen::MatrixXd> p;
  ForwardPass<double>(layers_, input, &p);
  // On the γ columns only, with the normalisation folded in: ∂AE'/∂γ = diag(s) J_x diag(1/s).
  JacobianHalves<float>(
      layers_, p,
      Eigen::MatrixXf(
          (layers_[0].weight.leftCols(input_size_) * gamma_scale_.cwiseInverse().asDiagonal())
              .cast<float>()),
      Eigen::MatrixXf((gamma_scale_.asDiagonal() * layers_[kNumLayers - 1].weight).cast<float>()),
      left, right);
}

Eigen::VectorXd StrainAutoencoder::VectorJacobianGamma(const Eigen::VectorXd& gamma,
                                                       const Eigen::VectorXd& cond,
                                                       const Eigen::VectorXd& v) const {
  CheckInputs(gamma, cond);
  SINEW_CHECK(v.size() == input_size_);
  Eigen::MatrixXd input(input_size_ + conditioning_size_, 1);
  input << gamma.cwiseQuotient(gamma_scale_), NormalizeConds(cond.transpose());
  std::vector<Eigen::MatrixXd> p;
  ForwardPass<double>(layers_, input, &p);
  // AE' = s ⊙ (y(γ / s, ĉ) − y(0, ĉ)): vᵀ∂AE'/∂γ = (J_xᵀ (s ⊙ v)) ⊘ s, J_x back-propagated.
  Eigen::VectorXd delta = gamma_scale_.cwiseProduct(v);  // the output layer is linear
  for (int k = kNumLayers - 1; k > 0; --k) {
    const Eigen::VectorXd da = layers_[k].weight.transpose() * delta;
    delta = da.cwiseProduct(ActivationDerivative(LayerActivation(k - 1), p[k]).col(0));
  }
  const Eigen::VectorXd dx = layers_[0].weight.leftCols(input_size_).transpose() * delta;
  return dx.cwiseQuotient(gamma_scale_);
}

Eigen::MatrixXd StrainAutoencoder::JacobianConditioning(const Eigen::VectorXd& gamma,
                                                        const Eigen::VectorXd& cond) const {
  CheckInputs(gamma, cond);
  const Eigen::VectorXd c = NormalizeConds(cond.transpose()).col(0);
  const Eigen::MatrixXd jac = InputJacobian(gamma.cwiseQuotient(gamma_scale_), c);
  const Eigen::MatrixXd jac0 = InputJacobian(Eigen::VectorXd::Zero(input_size_), c);
  return gamma_scale_.asDiagonal() *
         (jac.rightCols(conditioning_size_) - jac0.rightCols(conditioning_size_)) *
         cond_scale_.cwiseInverse().asDiagonal();
}

int StrainAutoencoder::num_parameters() const {
  int total = 0;
  for (const Layer& l : layers_) total += static_cast<int>(l.weight.size() + l.bias.size());
  return total;
}

Eigen::VectorXd StrainAutoencoder::GetParameters() const {
  Eigen::VectorXd params(num_parameters());
  int offset = 0;
  for (const Layer& l : layers_) {
    params.segment(offset, l.weight.size()) =
        Eigen::Map<const Eigen::VectorXd>(l.weight.data(), l.weight.size());
    offset += static_cast<int>(l.weight.size());
    params.segment(offset, l.bias.size()) = l.bias;
    offset += static_cast<int>(l.bias.size());
  }
  return params;
}

void StrainAutoencoder::SetParameters(const Eigen::VectorXd& params) {
  if (params.size() != num_parameters()) {
    SINEW_THROW_INPUT() << "autoencoder: expected " << num_parameters() << " parameters, got "
                        << params.size();
  }
  int offset = 0;
  for (Layer& l : layers_) {
    Eigen::Map<Eigen::VectorXd>(l.weight.data(), l.weight.size()) =
        params.segment(offset, l.weight.size());
    offset += static_cast<int>(l.weight.size());
    l.bias = params.segment(offset, l.bias.size());
    offset += static_cast<int>(l.bias.size());
  }
}

namespace {

std::vector<StrainAutoencoder::Layer> ZeroLike(
    const std::vector<StrainAutoencoder::Layer>& layers) {
  std::vector<StrainAutoencoder::Layer> z(layers.size());
  for (size_t k = 0; k < layers.size(); ++k) {
    z[k].weight = Eigen::MatrixXd::Zero(layers[k].weight.rows(), layers[k].weight.cols());
    z[k].bias = Eigen::VectorXd::Zero(layers[k].bias.size());
  }
  return z;
}

}  // namespace

double StrainAutoencoder::TrainingLoss(const Eigen::MatrixXd& noisy_gammas,
                                       const Eigen::MatrixXd& clean_gammas,
                                       const Eigen::MatrixXd& conds,
                                       Eigen::VectorXd* gradient) const {
  SINEW_CHECK(!empty()) << "autoencoder not initialised";
  SINEW_CHECK_EQ(noisy_gammas.cols(), input_size_);
  SINEW_CHECK_EQ(clean_gammas.cols(), input_size_);
  SINEW_CHECK_EQ(conds.cols(), conditioning_size_);
  const Eigen::MatrixXd xn = gamma_scale_.cwiseInverse().asDiagonal() * noisy_gammas.transpose();
  const Eigen::MatrixXd xc = gamma_scale_.cwiseInverse().asDiagonal() * clean_gammas.transpose();
  const Eigen::MatrixXd c = NormalizeConds(conds);
  Net<double> grads;
  const double loss =
      LossAndGradient(ToNet<double>(layers_), xn, xc, c, gradient ? &grads : nullptr);
  if (gradient) {
    StrainAutoencoder g;
    for (int k = 0; k < kNumLayers; ++k) g.layers_.push_back({grads.w[k], grads.b[k]});
    *gradient = g.GetParameters();
  }
  return loss;
}

AutoencoderTrainSummary StrainAutoencoder::Train(const AutoencoderTrainOptions& options,
                                                 const Eigen::MatrixXd& gammas,
                                                 const Eigen::MatrixXd& conds,
                                                 const Eigen::MatrixXd& val_gammas,
                                                 const Eigen::MatrixXd& val_conds) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  const int num = static_cast<int>(gammas.rows());
  const int n = static_cast<int>(gammas.cols());
  const int c = static_cast<int>(conds.cols());
  if (num < 1 || n < 1) SINEW_THROW_INPUT() << "autoencoder: empty training set";
  if (conds.rows() != num) {
    SINEW_THROW_INPUT() << "autoencoder: " << num << " training strains but " << conds.rows()
                        << " conditions";
  }
  const int num_val = static_cast<int>(val_gammas.rows());
  if (num_val > 0 &&
      (val_gammas.cols() != n || val_conds.rows() != num_val || val_conds.cols() != c)) {
    SINEW_THROW_INPUT() << "autoencoder: validation set must be K x " << n << " strains and K x "
                        << c << " conditions, got " << val_gammas.rows() << " x "
                        << val_gammas.cols() << " and " << val_conds.rows() << " x "
                        << val_conds.cols();
  }
  if (!gammas.allFinite() || !conds.allFinite() || !val_gammas.allFinite() ||
      !val_conds.allFinite()) {
    SINEW_THROW_INPUT() << "autoencoder: non-finite training or validation data";
  }

  for (const auto& pr : options.mirror_pairs) {
    if (pr.first >= n || pr.second >= n) {
      SINEW_THROW_INPUT() << "autoencoder: mirror pair (" << pr.first << ", " << pr.second
                          << ") out of range for " << n << " strains";
    }
  }
  *this = Initialize(options.layout, n, c, options.seed);

  // Normalisation: per-muscle std (about the mean) with a floor; conditions by mean and std.
  {
    Eigen::VectorXd gamma_std(n);
    for (int j = 0; j < n; ++j) {
      const double mean = gammas.col(j).mean();
      gamma_std[j] = std::sqrt((gammas.col(j).array() - mean).square().mean());
    }
    const double floor =
        std::max(1e-12, options.min_std_fraction *
                            Median(std::vector<double>(gamma_std.data(), gamma_std.data() + n)));
    for (int j = 0; j < n; ++j) gamma_std[j] = std::max(gamma_std[j], floor);
    Eigen::VectorXd offset(c), scale(c);
    for (int j = 0; j < c; ++j) {
      offset[j] = conds.col(j).mean();
      const double s = std::sqrt((conds.col(j).array() - offset[j]).square().mean());
      scale[j] = s > 1e-12 ? s : 1.0;
    }
    SetNormalization(gamma_std, offset, scale);
  }

  const Eigen::MatrixXd x_all = gamma_scale_.cwiseInverse().asDiagonal() * gammas.transpose();
  const Eigen::MatrixXd c_all = NormalizeConds(conds);

  // Monitor subset of the training set (evenly strided).
  std::vector<int> monitor;
  {
    const int count =
        options.max_monitor_samples > 0 ? std::min(num, options.max_monitor_samples) : num;
    for (int i = 0; i < count; ++i) {
      monitor.push_back(static_cast<int>(static_cast<int64_t>(i) * num / count));
    }
  }
  Eigen::MatrixXd monitor_gammas(monitor.size(), n), monitor_conds(monitor.size(), c);
  for (size_t i = 0; i < monitor.size(); ++i) {
    monitor_gammas.row(i) = gammas.row(monitor[i]);
    monitor_conds.row(i) = conds.row(monitor[i]);
  }
  // RMSE of AE'(γ) − γ in strain units, in chunks of 256 samples (cache-friendly, no large
  // allocations); in float32 during float32 training, double for the final numbers.
  auto rmse_impl = [&](auto scalar_tag, const Eigen::MatrixXd& g, const Eigen::MatrixXd& cc) {
    using S = std::decay_t<decltype(scalar_tag)>;
    if (g.rows() == 0) return 0.0;
    const Net<S> net = ToNet<S>(layers_);
    const Vec<S> inv_scale = gamma_scale_.cwiseInverse().cast<S>();
    double sum = 0.0;
    for (int64_t r0 = 0; r0 < g.rows(); r0 += 256) {
      const int rows = static_cast<int>(std::min<int64_t>(256, g.rows() - r0));
      const Mat<S> x = inv_scale.asDiagonal() * g.middleRows(r0, rows).transpose().cast<S>();
      const Mat<S> cn = NormalizeConds(cc.middleRows(r0, rows)).cast<S>();
      // Loss in normalised units with x as both noisy and clean input, rescaled per muscle.
      Mat<S> input(n + c, 2 * rows);
      input << x, Mat<S>::Zero(n, rows), cn, cn;
      std::vector<Mat<S>> a;
      ForwardPass(net, std::move(input), &a);
      const Mat<S> e = a[kNumLayers].leftCols(rows) - a[kNumLayers].rightCols(rows) - x;
      sum += (gamma_scale_.asDiagonal() * e.template cast<double>()).squaredNorm();
    }
    return std::sqrt(sum / static_cast<double>(g.size()));
  };
  auto rmse = [&](const Eigen::MatrixXd& g, const Eigen::MatrixXd& cc) {
    return options.float32_training ? rmse_impl(float(0), g, cc) : rmse_impl(double(0), g, cc);
  };

  AutoencoderTrainSummary summary;
  std::vector<Layer> adam_m = ZeroLike(layers_), adam_v = ZeroLike(layers_);
  std::vector<Layer> best = layers_;
  double best_val = std::numeric_limits<double>::infinity();
  Random random(options.seed ^ 0x5eedf00dULL);
  std::vector<int> order(num);
  std::iota(order.begin(), order.end(), 0);
  double lr = options.learning_rate;
  int64_t step = 0;
  std::vector<Layer> grads = ZeroLike(layers_);
  Net<float> grads_f;
  Net<double> grads_d;
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    // Fisher–Yates with the deterministic generator.
    for (int i = num - 1; i > 0; --i) std::swap(order[i], order[random.UniformInt(i + 1)]);
    for (int b0 = 0; b0 < num; b0 += options.batch_size) {
      const int bsize = std::min(options.batch_size, num - b0);
      Eigen::MatrixXd x_clean(n, bsize), cb(c, bsize);
      for (int i = 0; i < bsize; ++i) {
        x_clean.col(i) = x_all.col(order[b0 + i]);
        cb.col(i) = c_all.col(order[b0 + i]);
      }
      Eigen::MatrixXd x_noisy = x_clean;
      if (options.noise_std > 0.0) {
        // Box–Muller, both outputs used.
        double* data = x_noisy.data();
        const int64_t total = x_noisy.size();
        for (int64_t i = 0; i < total; i += 2) {
          const double u1 = 1.0 - random.Uniform(), u2 = random.Uniform();
          const double r = options.noise_std * std::sqrt(-2.0 * std::log(u1));
          data[i] += r * std::cos(2.0 * M_PI * u2);
          if (i + 1 < total) data[i + 1] += r * std::sin(2.0 * M_PI * u2);
        }
      }
      if (options.mask_fraction > 0.0) {
        for (int64_t i = 0; i < x_noisy.size(); ++i) {
          if (random.Uniform() < options.mask_fraction) x_noisy.data()[i] = 0.0;
        }
      }
      if (options.pair_fraction > 0.0 && !options.mirror_pairs.empty()) {
        const int num_pairs = static_cast<int>(options.mirror_pairs.size());
        for (int i = 0; i < bsize; ++i) {
          if (random.Uniform() >= options.pair_fraction) continue;
          const auto& pr = options.mirror_pairs[random.UniformInt(num_pairs)];
          const int j = random.UniformInt(2) == 0 ? pr.first : pr.second;
          x_noisy(j, i) = x_clean(j, i) * random.Uniform(-0.5, 0.5);
        }
      }
      if (options.float32_training) {
        LossAndGradient(ToNet<float>(layers_), Mat<float>(x_noisy.cast<float>()),
                        Mat<float>(x_clean.cast<float>()), Mat<float>(cb.cast<float>()), &grads_f);
        for (int k = 0; k < kNumLayers; ++k) {
          grads[k].weight = grads_f.w[k].cast<double>();
          grads[k].bias = grads_f.b[k].cast<double>();
        }
      } else {
        LossAndGradient(ToNet<double>(layers_), x_noisy, x_clean, cb, &grads_d);
        for (int k = 0; k < kNumLayers; ++k) {
          grads[k].weight = grads_d.w[k];
          grads[k].bias = grads_d.b[k];
        }
      }
      // Adam with bias correction; decoupled weight decay.
      ++step;
      const double bc1 = 1.0 - std::pow(options.beta1, static_cast<double>(step));
      const double bc2 = 1.0 - std::pow(options.beta2, static_cast<double>(step));
      const double step_size = lr / bc1;
      const double b1 = options.beta1, b2 = options.beta2, eps = options.epsilon;
      auto update = [&](auto& param, auto& m, auto& v, const auto& g) {
        m = b1 * m + (1.0 - b1) * g;
        v = b2 * v + (1.0 - b2) * g.cwiseProduct(g);
        if (options.weight_decay > 0.0) param *= (1.0 - lr * options.weight_decay);
        param.array() -= step_size * m.array() / ((v.array() / bc2).sqrt() + eps);
      };
      for (int k = 0; k < kNumLayers; ++k) {
        update(layers_[k].weight, adam_m[k].weight, adam_v[k].weight, grads[k].weight);
        update(layers_[k].bias, adam_m[k].bias, adam_v[k].bias, grads[k].bias);
      }
    }
    lr *= options.learning_rate_decay;
    summary.train_rmse.push_back(rmse(monitor_gammas, monitor_conds));
    if (num_val > 0) {
      const double v = rmse(val_gammas, val_conds);
      summary.validation_rmse.push_back(v);
      if (v < best_val) {
        best_val = v;
        best = layers_;
        summary.best_epoch = epoch;
      }
      if (options.early_stopping_patience > 0 &&
          epoch - summary.best_epoch >= options.early_stopping_patience) {
        break;
      }
    }
  }
  if (num_val > 0 && options.keep_best_validation && summary.best_epoch >= 0) {
    layers_ = best;
  } else {
    summary.best_epoch = static_cast<int>(summary.train_rmse.size()) - 1;
  }
  summary.final_train_rmse = rmse_impl(double(0), monitor_gammas, monitor_conds);
  summary.final_validation_rmse = rmse_impl(double(0), val_gammas, val_conds);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

namespace {

// Distance (normalised units) from each column of q (n x K) to the nearest column of ref (n x R).
Eigen::VectorXd NearestDistances(const Eigen::MatrixXd& q, const Eigen::MatrixXd& ref) {
  Eigen::VectorXd best =
      Eigen::VectorXd::Constant(q.cols(), std::numeric_limits<double>::infinity());
  if (ref.cols() == 0) return best;
  const Eigen::RowVectorXd q2 = q.colwise().squaredNorm();
  for (int64_t r0 = 0; r0 < ref.cols(); r0 += 1024) {
    const int cols = static_cast<int>(std::min<int64_t>(1024, ref.cols() - r0));
    const Eigen::MatrixXd r = ref.middleCols(r0, cols);
    // ‖a − b‖² = ‖a‖² + ‖b‖² − 2 a·b, R x K.
    Eigen::MatrixXd d = -2.0 * (r.transpose() * q);
    d.colwise() += r.colwise().squaredNorm().transpose();
    d.rowwise() += q2;
    best = best.cwiseMin(d.colwise().minCoeff().transpose());
  }
  return best.cwiseMax(0.0).cwiseSqrt();
}

double MedianOf(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

}  // namespace

AutoencoderPlausibility EvaluatePlausibility(const StrainAutoencoder& ae,
                                             const Eigen::MatrixXd& gammas,
                                             const Eigen::MatrixXd& conds,
                                             const Eigen::MatrixXd& reference,
                                             const std::vector<std::pair<int, int>>& pairs,
                                             const PlausibilityOptions& options) {
  SINEW_CHECK(!ae.empty()) << "autoencoder not trained";
  const int n = ae.input_size();
  SINEW_CHECK_EQ(gammas.cols(), n);
  SINEW_CHECK_EQ(reference.cols(), n);
  SINEW_CHECK_EQ(conds.rows(), gammas.rows());
  AutoencoderPlausibility out;
  out.strain_rms = std::sqrt(gammas.squaredNorm() / std::max<double>(1.0, gammas.size()));
  out.noise_std = options.noise_fraction * out.strain_rms;
  // Evaluation rows: evenly strided, non-zero.
  std::vector<int> rows;
  {
    const int count = options.max_samples > 0
                          ? std::min<int>(static_cast<int>(gammas.rows()), options.max_samples)
                          : static_cast<int>(gammas.rows());
    for (int i = 0; i < count; ++i) {
      const int r = static_cast<int>(static_cast<int64_t>(i) * gammas.rows() / count);
      if (gammas.row(r).norm() > 1e-12) rows.push_back(r);
    }
  }
  const int k = static_cast<int>(rows.size());
  if (k == 0) return out;
  Eigen::MatrixXd g(k, n), cc(k, conds.cols());
  for (int i = 0; i < k; ++i) {
    g.row(i) = gammas.row(rows[i]);
    cc.row(i) = conds.row(rows[i]);
  }
  Random random(options.seed);
  Eigen::MatrixXd noisy = g;
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < n; ++j) noisy(i, j) += out.noise_std * random.Normal();
  }
  // One-of-a-pair inputs (only rows where a pair is active on both sides).
  std::vector<int> pair_rows;
  Eigen::MatrixXd one(k, n);
  for (int i = 0; i < k; ++i) {
    int best = -1;
    double best_v = 0.0;
    for (size_t p = 0; p < pairs.size(); ++p) {
      const double v = std::min(std::abs(g(i, pairs[p].first)), std::abs(g(i, pairs[p].second)));
      if (v > best_v) {
        best_v = v;
        best = static_cast<int>(p);
      }
    }
    if (best >= 0 && best_v > options.min_pair_fraction * out.strain_rms) {
      one.row(pair_rows.size()) = g.row(i);
      one(pair_rows.size(), pairs[best].second) = 0.0;
      pair_rows.push_back(i);
    }
  }
  one.conservativeResize(static_cast<int>(pair_rows.size()), n);

  const Eigen::VectorXd inv_scale = ae.gamma_scale().cwiseInverse();
  const Eigen::MatrixXd ref = inv_scale.asDiagonal() * reference.transpose();
  auto relative_change = [](const Eigen::MatrixXd& in, const Eigen::MatrixXd& outm,
                            PlausibilityStats* st) {
    std::vector<double> v;
    for (int i = 0; i < in.rows(); ++i) {
      v.push_back((outm.row(i) - in.row(i)).norm() / std::max(in.row(i).norm(), 1e-300));
    }
    st->samples = static_cast<int>(v.size());
    st->mean_relative_change =
        v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    st->median_relative_change = MedianOf(v);
  };
  auto implausible = [&](const Eigen::MatrixXd& in, const Eigen::MatrixXd& src,
                         const Eigen::MatrixXd& cond, PlausibilityStats* st) {
    if (in.rows() == 0) return;
    const Eigen::MatrixXd p = ae.ProjectBatch(in, cond);
    relative_change(in, p, st);
    const Eigen::VectorXd before = NearestDistances(inv_scale.asDiagonal() * in.transpose(), ref);
    const Eigen::VectorXd after = NearestDistances(inv_scale.asDiagonal() * p.transpose(), ref);
    double source = 0.0, manifold = 0.0;
    int closer = 0;
    for (int i = 0; i < in.rows(); ++i) {
      source += (p.row(i) - src.row(i)).norm() / std::max((in.row(i) - src.row(i)).norm(), 1e-300);
      manifold += after[i] / std::max(before[i], 1e-300);
      closer += after[i] < before[i];
    }
    st->mean_source_distance_ratio = source / in.rows();
    st->mean_manifold_distance_ratio = manifold / in.rows();
    st->fraction_moved_closer = static_cast<double>(closer) / in.rows();
  };
  relative_change(g, ae.ProjectBatch(g, cc), &out.plausible);
  implausible(noisy, g, cc, &out.noise);
  if (!pair_rows.empty()) {
    Eigen::MatrixXd src(pair_rows.size(), n), pc(pair_rows.size(), cc.cols());
    for (size_t i = 0; i < pair_rows.size(); ++i) {
      src.row(i) = g.row(pair_rows[i]);
      pc.row(i) = cc.row(pair_rows[i]);
    }
    implausible(one, src, pc, &out.one_of_pair);
  }
  return out;
}

void StrainAutoencoder::Save(const std::string& dir, const std::string& prefix) const {
  SINEW_CHECK(!empty()) << "saving an empty autoencoder";
  MakeDirectories(dir);
  Json j = MakeJsonDocument(kFormat, 1);
  j["input_size"] = input_size_;
  j["conditioning_size"] = conditioning_size_;
  j["layer_sizes"] = LayerSizes();
  j["activations"] = std::vector<std::string>(kActivations, kActivations + kNumLayers);
  j["neutral_preserving"] = "AE'(g, c) = AE(g, c) - AE(0, c)";
  Json files = Json::array();
  for (int k = 0; k < kNumLayers; ++k) {
    const std::string w = prefix + "_w" + std::to_string(k) + ".npy";
    const std::string b = prefix + "_b" + std::to_string(k) + ".npy";
    WriteNpy(JoinPath(dir, w), MatrixToNpy(layers_[k].weight, NpyDtype::kFloat64));
    const Eigen::VectorXd& bias = layers_[k].bias;
    WriteNpy(JoinPath(dir, b),
             MakeNpy(NpyDtype::kFloat64, {static_cast<int64_t>(bias.size())}, bias.data()));
    files.push_back({{"weight", w}, {"bias", b}});
  }
  j["layers"] = files;
  auto write_vector = [&](const std::string& key, const Eigen::VectorXd& v) {
    const std::string name = prefix + "_" + key + ".npy";
    WriteNpy(JoinPath(dir, name),
             MakeNpy(NpyDtype::kFloat64, {static_cast<int64_t>(v.size())}, v.data()));
    j[key] = name;
  };
  write_vector("gamma_scale", gamma_scale_);
  write_vector("cond_offset", cond_offset_);
  write_vector("cond_scale", cond_scale_);
  WriteJson(JoinPath(dir, prefix + ".json"), j);
}

StrainAutoencoder StrainAutoencoder::Load(const std::string& dir, const std::string& prefix) {
  const std::string path = JoinPath(dir, prefix + ".json");
  const Json j = ReadJsonFormat(path, kFormat, 1);
  const JsonReader r(j, path);
  const int n = r.Int("input_size");
  const int c = r.Int("conditioning_size");
  if (n < 1) r.Fail("input_size", "a positive integer");
  if (c < 0) r.Fail("conditioning_size", "a non-negative integer");
  const std::vector<int> sizes = r.Ints("layer_sizes", kNumLayers + 1);
  if (sizes.front() != n + c || sizes.back() != n) {
    r.Fail("layer_sizes", "first = input_size + conditioning_size and last = input_size");
  }
  for (int s : sizes) {
    if (s < 1) r.Fail("layer_sizes", "positive widths");
  }
  const JsonReader layers = r.At("layers");
  if (layers.Size() != kNumLayers) r.Fail("layers", "6 entries");
  auto read = [&](const std::string& name, const std::vector<int64_t>& shape) {
    const std::string file = JoinPath(dir, name);
    const NpyArray a = ReadNpy(file);
    CheckShape(a, shape, file);
    CheckFinite(a, file);
    return a;
  };
  auto read_vector = [&](const std::string& name, int size) {
    const std::vector<double> v = NpyToVector(read(name, {size}));
    return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data(), size));
  };
  StrainAutoencoder ae;
  ae.input_size_ = n;
  ae.conditioning_size_ = c;
  for (int k = 0; k < kNumLayers; ++k) {
    const JsonReader entry = layers.At(static_cast<size_t>(k));
    Layer layer;
    const std::string w = entry.String("weight");
    layer.weight = NpyToMatrix(read(w, {sizes[k + 1], sizes[k]}), JoinPath(dir, w), sizes[k]);
    layer.bias = read_vector(entry.String("bias"), sizes[k + 1]);
    ae.layers_.push_back(std::move(layer));
  }
  ae.gamma_scale_ = Eigen::VectorXd::Ones(n);
  ae.cond_offset_ = Eigen::VectorXd::Zero(c);
  ae.cond_scale_ = Eigen::VectorXd::Ones(c);
  ae.SetNormalization(read_vector(r.String("gamma_scale"), n),
                      read_vector(r.String("cond_offset"), c),
                      read_vector(r.String("cond_scale"), c));
  return ae;
}

}  // namespace sinew
