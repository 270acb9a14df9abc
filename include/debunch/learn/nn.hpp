// Small dense networks for the learner (model.md §4): a multilayer perceptron on Eigen with a
// hand-derived backward pass, orthogonal initialization and Adam. Double precision;
// a batch is a matrix whose columns are samples.
//
// Reproducibility: every random number comes from debunch::Rng (portable SplitMix64), and
// every reduction runs in a fixed order on one thread, so the same seed gives the same
// parameters bit for bit for a given build (Eigen's kernels are chosen at compile time).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "debunch/common/random.hpp"

namespace debunch {

// y = W_L tanh(... tanh(W_1 x + b_1) ...) + b_L: tanh on the hidden layers, linear output.
//
// All parameters live in one flat vector, layer after layer, each layer's weight matrix
// (outputs x inputs, column-major, as Eigen stores it) followed by its bias. That vector is
// the network's flattened form for optimizers and files; weight(l) and bias(l) are views.
class Mlp {
 public:
  Mlp() = default;
  // sizes = {inputs, hidden_1, ..., hidden_n, outputs}; at least {inputs, outputs}.
  // Parameters start at zero: call initialize_orthogonal().
  explicit Mlp(std::vector<int> sizes);
  Mlp(int inputs, const std::vector<int>& hidden, int outputs);

  const std::vector<int>& sizes() const { return sizes_; }
  int inputs() const { return sizes_.front(); }
  int outputs() const { return sizes_.back(); }
  int layers() const { return static_cast<int>(sizes_.size()) - 1; }  // affine layers
  Eigen::Index parameter_count() const { return params_.size(); }

  // Flattened parameters (the layout above); set_parameters checks the size.
  const Eigen::VectorXd& parameters() const { return params_; }
  Eigen::VectorXd& parameters() { return params_; }
  void set_parameters(const Eigen::VectorXd& flat);

  Eigen::Map<const Eigen::MatrixXd> weight(int layer) const;
  Eigen::Map<Eigen::MatrixXd> weight(int layer);
  Eigen::Map<const Eigen::VectorXd> bias(int layer) const;
  Eigen::Map<Eigen::VectorXd> bias(int layer);
  // Offsets of a layer's weight and bias inside the flat vector.
  Eigen::Index weight_offset(int layer) const { return offsets_[static_cast<size_t>(layer)]; }
  Eigen::Index bias_offset(int layer) const;

  // Orthogonal initialization (Saxe et al. 2014): each weight matrix is the orthonormal
  // factor of the QR decomposition of a standard-normal matrix drawn from `rng` (signs fixed
  // by diag(R) so the result is uniform on the orthogonal group), times the gain:
  // `hidden_gain` for hidden layers (sqrt 2 by convention), `output_gain` for the last
  // (0.01 for an actor, 1 for a critic). Biases are zero. Draws row by row, layer by layer.
  void initialize_orthogonal(Rng& rng, double hidden_gain, double output_gain);

  // Activations of a batched forward pass: a[0] = input, a[l + 1] = output of layer l.
  struct Cache {
    std::vector<Eigen::MatrixXd> a;
    // Scratch of backward() per layer (dL/dz, W^T dL/dz and W^T), kept so that a cache
    // reused over many batches of one size allocates nothing after the first.
    mutable std::vector<Eigen::MatrixXd> delta, back, wt;
  };
  // Batched forward, keeping what backward() needs. Returns the output (cache.a.back()).
  const Eigen::MatrixXd& forward(const Eigen::MatrixXd& x, Cache& cache) const;
  Eigen::MatrixXd forward(const Eigen::MatrixXd& x) const;

  // Backward pass for a batch: given dL/dy (outputs x n), writes dL/dtheta (size
  // parameter_count(), flat layout) into `grad`, and dL/dx into `dx` when non-null.
  //   layer l: z = W a + b;  dW = delta a^T,  db = sum over columns of delta,
  //   delta_prev = (W^T delta) .* (1 - a^2)   (tanh' = 1 - tanh^2).
  void backward(const Cache& cache, const Eigen::MatrixXd& dy, Eigen::VectorXd& grad,
                Eigen::MatrixXd* dx = nullptr) const;

  // Preallocated buffers for one-sample inference: no heap allocation per call.
  class Workspace {
   public:
    Workspace() = default;
    explicit Workspace(const Mlp& net);

   private:
    friend class Mlp;
    std::vector<Eigen::VectorXd> a_;
  };
  // One sample: x has inputs() values, y receives outputs() values.
  void forward_one(const double* x, double* y, Workspace& ws) const;

 private:
  std::vector<int> sizes_;
  std::vector<Eigen::Index> offsets_;  // weight offset of each layer
  Eigen::VectorXd params_;
};

// Adam (Kingma & Ba 2015) with bias correction and optional global-norm clipping:
//   g <- g * min(1, max_norm / |g|)   (when max_grad_norm > 0)
//   m <- b1 m + (1 - b1) g;  v <- b2 v + (1 - b2) g^2;  t <- t + 1
//   theta <- theta - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
struct AdamConfig {
  double learning_rate = 3e-4;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-8;
  double max_grad_norm = 0.0;  // 0: no clipping
};

class Adam {
 public:
  Adam() = default;
  Adam(Eigen::Index parameters, AdamConfig config);

  // One step on `params` with gradient `grad` (of the loss to minimize). Returns the
  // gradient's global norm before clipping.
  double step(Eigen::Ref<Eigen::VectorXd> params, const Eigen::Ref<const Eigen::VectorXd>& grad);

  const AdamConfig& config() const { return config_; }
  void set_learning_rate(double lr) { config_.learning_rate = lr; }
  // State, for checkpoints.
  const Eigen::VectorXd& first_moment() const { return m_; }
  const Eigen::VectorXd& second_moment() const { return v_; }
  int64_t steps() const { return t_; }
  void set_state(const Eigen::VectorXd& m, const Eigen::VectorXd& v, int64_t steps);

 private:
  AdamConfig config_;
  Eigen::VectorXd m_, v_;
  int64_t t_ = 0;
};

// x^n by repeated squaring: exact IEEE operations, the same on every machine.
double integer_power(double x, int64_t n);

// A 64-bit fingerprint of the bits of a vector of doubles, as 16 hex digits (file checksums).
std::string fingerprint(const Eigen::VectorXd& values);

}  // namespace debunch
