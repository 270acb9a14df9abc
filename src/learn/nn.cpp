// Dense networks, orthogonal initialization and Adam (see nn.hpp).
#include "debunch/learn/nn.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include <Eigen/QR>

#include "debunch/common/error.hpp"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define DEBUNCH_NN_AVX 1
#endif

namespace debunch {

namespace {

// ---------------------------------------------------------------------------------------
// The three large products of a batch (forward W a, backward delta a^T and W^T delta) on
// 4-wide AVX when the CPU has it, giving the same bits as Eigen's product.
//
// Eigen's GEBP kernel (SSE2 build, Eigen 3.4) computes every entry of C = A B whose row
// block is a full 2-packet panel, C having 4-column panels, with the depth K in one block
// (K is at most 256 here, below its L1-derived depth block), as
//   acc = 0;  acc = acc + A(i,k) * B(k,j) for k = 0 ... K-1 (a multiply, then an add);
//   C(i,j) = 0 + 1 * acc.
// The kernel below makes exactly those operations in that order, four rows at a time, so
// the result is the same bit for bit (tests/learn/nn_test.cpp checks it against Eigen and a
// plain loop); only the width of the registers differs. Other shapes go to Eigen.
bool gemm_fits(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
  return m % 8 == 0 && n % 4 == 0 && k >= 1 && k <= 256 && m > 0 && n > 0;
}

#ifdef DEBUNCH_NN_AVX
bool have_avx() {
  static const bool yes = __builtin_cpu_supports("avx") != 0;
  return yes;
}

// C (m x n, column-major, ld m) = A (m x k, column-major, ld m) times B, with
// B(kk, j) = b[kk * b_k + j * b_j]. m % 8 == 0, n % 4 == 0.
__attribute__((target("avx"))) void gemm_avx(Eigen::Index m, Eigen::Index n, Eigen::Index k, const double* a,
                                             const double* b, Eigen::Index b_k, Eigen::Index b_j, double* c) {
  const __m256d zero = _mm256_setzero_pd();
  for (Eigen::Index j = 0; j < n; j += 4) {
    const double* b0 = b + j * b_j;
    const double* b1 = b0 + b_j;
    const double* b2 = b1 + b_j;
    const double* b3 = b2 + b_j;
    for (Eigen::Index i = 0; i < m; i += 8) {
      __m256d c00 = zero, c01 = zero, c02 = zero, c03 = zero;
      __m256d c10 = zero, c11 = zero, c12 = zero, c13 = zero;
      const double* ak = a + i;
      for (Eigen::Index kk = 0; kk < k; ++kk, ak += m) {
        const __m256d a0 = _mm256_loadu_pd(ak);
        const __m256d a1 = _mm256_loadu_pd(ak + 4);
        const Eigen::Index at = kk * b_k;
        __m256d x = _mm256_broadcast_sd(b0 + at);
        c00 = _mm256_add_pd(c00, _mm256_mul_pd(a0, x));
        c10 = _mm256_add_pd(c10, _mm256_mul_pd(a1, x));
        x = _mm256_broadcast_sd(b1 + at);
        c01 = _mm256_add_pd(c01, _mm256_mul_pd(a0, x));
        c11 = _mm256_add_pd(c11, _mm256_mul_pd(a1, x));
        x = _mm256_broadcast_sd(b2 + at);
        c02 = _mm256_add_pd(c02, _mm256_mul_pd(a0, x));
        c12 = _mm256_add_pd(c12, _mm256_mul_pd(a1, x));
        x = _mm256_broadcast_sd(b3 + at);
        c03 = _mm256_add_pd(c03, _mm256_mul_pd(a0, x));
        c13 = _mm256_add_pd(c13, _mm256_mul_pd(a1, x));
      }
      // C = 0 + acc, as Eigen's zeroed destination plus alpha (1) times the accumulator.
      double* cj = c + i + j * m;
      _mm256_storeu_pd(cj, _mm256_add_pd(zero, c00));
      _mm256_storeu_pd(cj + 4, _mm256_add_pd(zero, c10));
      _mm256_storeu_pd(cj + m, _mm256_add_pd(zero, c01));
      _mm256_storeu_pd(cj + m + 4, _mm256_add_pd(zero, c11));
      _mm256_storeu_pd(cj + 2 * m, _mm256_add_pd(zero, c02));
      _mm256_storeu_pd(cj + 2 * m + 4, _mm256_add_pd(zero, c12));
      _mm256_storeu_pd(cj + 3 * m, _mm256_add_pd(zero, c03));
      _mm256_storeu_pd(cj + 3 * m + 4, _mm256_add_pd(zero, c13));
    }
  }
}
#endif

// out = w * x (w: a layer's weights, x: a batch).
void product(const Eigen::Map<const Eigen::MatrixXd>& w, const Eigen::MatrixXd& x, Eigen::MatrixXd& out) {
#ifdef DEBUNCH_NN_AVX
  if (have_avx() && gemm_fits(w.rows(), x.cols(), w.cols())) {
    out.resize(w.rows(), x.cols());
    gemm_avx(w.rows(), x.cols(), w.cols(), w.data(), x.data(), 1, x.rows(), out.data());
    return;
  }
#endif
  out.noalias() = w * x;
}

// gw = delta * a^T (the weight gradient; gw is the gradient vector's slice).
void product_transposed(const Eigen::MatrixXd& delta, const Eigen::MatrixXd& a, Eigen::Map<Eigen::MatrixXd>& gw) {
#ifdef DEBUNCH_NN_AVX
  if (have_avx() && gemm_fits(delta.rows(), a.rows(), delta.cols())) {
    gemm_avx(delta.rows(), a.rows(), delta.cols(), delta.data(), a.data(), a.rows(), 1, gw.data());
    return;
  }
#endif
  gw.noalias() = delta * a.transpose();
}

// out = w^T * delta; `wt` keeps w^T (a copy, exact) between calls.
void transposed_product(const Eigen::Map<const Eigen::MatrixXd>& w, const Eigen::MatrixXd& delta,
                        Eigen::MatrixXd& wt, Eigen::MatrixXd& out) {
#ifdef DEBUNCH_NN_AVX
  if (have_avx() && gemm_fits(w.cols(), delta.cols(), w.rows())) {
    wt = w.transpose();
    out.resize(w.cols(), delta.cols());
    gemm_avx(w.cols(), delta.cols(), w.rows(), wt.data(), delta.data(), 1, delta.rows(), out.data());
    return;
  }
#endif
  out.noalias() = w.transpose() * delta;
}

// tanh(z) = 1 - 2 / (exp(2z) + 1) on Eigen's vectorized exp: about 3x faster than
// std::tanh element by element, within 4e-16 of it, and saturating correctly to +-1.
// (The backward pass uses 1 - a^2 of the value computed here, so it stays consistent.)
template <class Derived>
void tanh_in_place(Eigen::MatrixBase<Derived>& m) {
  m.derived().array() = 1.0 - 2.0 / ((2.0 * m.derived().array()).exp() + 1.0);
}
}  // namespace

Mlp::Mlp(std::vector<int> sizes) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) throw Error("a network needs at least an input and an output size");
  Eigen::Index total = 0;
  for (size_t l = 0; l + 1 < sizes_.size(); ++l) {
    if (sizes_[l] < 1 || sizes_[l + 1] < 1) throw Error("network layer sizes must be positive");
    offsets_.push_back(total);
    total += static_cast<Eigen::Index>(sizes_[l + 1]) * (sizes_[l] + 1);
  }
  params_ = Eigen::VectorXd::Zero(total);
}

Mlp::Mlp(int inputs, const std::vector<int>& hidden, int outputs)
    : Mlp([&] {
        std::vector<int> s{inputs};
        s.insert(s.end(), hidden.begin(), hidden.end());
        s.push_back(outputs);
        return s;
      }()) {}

void Mlp::set_parameters(const Eigen::VectorXd& flat) {
  if (flat.size() != params_.size()) {
    throw Error("network expects " + std::to_string(params_.size()) + " parameters, got " +
                std::to_string(flat.size()));
  }
  params_ = flat;
}

Eigen::Index Mlp::bias_offset(int layer) const {
  const size_t l = static_cast<size_t>(layer);
  return offsets_[l] + static_cast<Eigen::Index>(sizes_[l + 1]) * sizes_[l];
}

Eigen::Map<const Eigen::MatrixXd> Mlp::weight(int layer) const {
  const size_t l = static_cast<size_t>(layer);
  return {params_.data() + offsets_[l], sizes_[l + 1], sizes_[l]};
}
Eigen::Map<Eigen::MatrixXd> Mlp::weight(int layer) {
  const size_t l = static_cast<size_t>(layer);
  return {params_.data() + offsets_[l], sizes_[l + 1], sizes_[l]};
}
Eigen::Map<const Eigen::VectorXd> Mlp::bias(int layer) const {
  return {params_.data() + bias_offset(layer), sizes_[static_cast<size_t>(layer) + 1]};
}
Eigen::Map<Eigen::VectorXd> Mlp::bias(int layer) {
  return {params_.data() + bias_offset(layer), sizes_[static_cast<size_t>(layer) + 1]};
}

void Mlp::initialize_orthogonal(Rng& rng, double hidden_gain, double output_gain) {
  for (int l = 0; l < layers(); ++l) {
    const Eigen::Index rows = sizes_[static_cast<size_t>(l) + 1];
    const Eigen::Index cols = sizes_[static_cast<size_t>(l)];
    // A tall Gaussian matrix (max x min); its thin Q has orthonormal columns.
    const Eigen::Index tall = std::max(rows, cols), wide = std::min(rows, cols);
    Eigen::MatrixXd a(tall, wide);
    for (Eigen::Index i = 0; i < tall; ++i)
      for (Eigen::Index j = 0; j < wide; ++j) a(i, j) = rng.normal();
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
    Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(tall, wide);
    const Eigen::VectorXd r_diag = qr.matrixQR().diagonal();
    for (Eigen::Index j = 0; j < wide; ++j)
      if (r_diag(j) < 0.0) q.col(j) = -q.col(j);  // Q diag(sign R): Haar-uniform
    const double gain = l + 1 == layers() ? output_gain : hidden_gain;
    if (rows >= cols) {
      weight(l) = gain * q;
    } else {
      weight(l) = gain * q.transpose();
    }
    bias(l).setZero();
  }
}

const Eigen::MatrixXd& Mlp::forward(const Eigen::MatrixXd& x, Cache& cache) const {
  if (x.rows() != inputs()) {
    throw std::invalid_argument("Mlp::forward: input has " + std::to_string(x.rows()) +
                                " rows, the network takes " + std::to_string(inputs()));
  }
  const size_t n_layers = static_cast<size_t>(layers());
  cache.a.resize(n_layers + 1);
  cache.a[0] = x;
  for (int l = 0; l < layers(); ++l) {
    const size_t i = static_cast<size_t>(l);
    Eigen::MatrixXd& out = cache.a[i + 1];
    product(weight(l), cache.a[i], out);
    out.colwise() += bias(l);
    if (l + 1 < layers()) tanh_in_place(out);
  }
  return cache.a.back();
}

Eigen::MatrixXd Mlp::forward(const Eigen::MatrixXd& x) const {
  Cache cache;
  return forward(x, cache);
}

void Mlp::backward(const Cache& cache, const Eigen::MatrixXd& dy, Eigen::VectorXd& grad,
                   Eigen::MatrixXd* dx) const {
  if (cache.a.size() != static_cast<size_t>(layers()) + 1 || dy.rows() != outputs() ||
      dy.cols() != cache.a[0].cols()) {
    throw std::invalid_argument("Mlp::backward: cache or gradient does not match the network");
  }
  grad.resize(params_.size());
  cache.delta.resize(cache.a.size());
  cache.back.resize(cache.a.size());
  cache.wt.resize(cache.a.size());
  const Eigen::MatrixXd* delta = &dy;  // dL/dz of the current layer (linear output: dz = dy)
  for (int l = layers() - 1; l >= 0; --l) {
    const size_t i = static_cast<size_t>(l);
    const Eigen::MatrixXd& a_in = cache.a[i];
    Eigen::Map<Eigen::MatrixXd> gw(grad.data() + offsets_[i], sizes_[i + 1], sizes_[i]);
    Eigen::Map<Eigen::VectorXd> gb(grad.data() + bias_offset(l), sizes_[i + 1]);
    product_transposed(*delta, a_in, gw);
    gb = delta->rowwise().sum();
    if (l == 0) {
      if (dx != nullptr) *dx = weight(l).transpose() * *delta;
    } else {
      Eigen::MatrixXd& back = cache.back[i];
      transposed_product(weight(l), *delta, cache.wt[i], back);
      // a_in = tanh(z_prev): dL/dz_prev = dL/da_in .* (1 - a_in^2)
      Eigen::MatrixXd& prev = cache.delta[i - 1];
      prev = (back.array() * (1.0 - a_in.array().square())).matrix();
      delta = &prev;
    }
  }
}

Mlp::Workspace::Workspace(const Mlp& net) {
  a_.resize(net.sizes().size());
  for (size_t l = 0; l < a_.size(); ++l) a_[l] = Eigen::VectorXd::Zero(net.sizes()[l]);
}

void Mlp::forward_one(const double* x, double* y, Workspace& ws) const {
  if (ws.a_.size() != sizes_.size()) ws = Workspace(*this);
  ws.a_[0] = Eigen::Map<const Eigen::VectorXd>(x, inputs());
  for (int l = 0; l < layers(); ++l) {
    const size_t i = static_cast<size_t>(l);
    Eigen::VectorXd& out = ws.a_[i + 1];
    out.noalias() = weight(l) * ws.a_[i];
    out += bias(l);
    if (l + 1 < layers()) tanh_in_place(out);
  }
  Eigen::Map<Eigen::VectorXd>(y, outputs()) = ws.a_.back();
}

// ---------------------------------------------------------------------------------------

Adam::Adam(Eigen::Index parameters, AdamConfig config)
    : config_(config), m_(Eigen::VectorXd::Zero(parameters)), v_(Eigen::VectorXd::Zero(parameters)) {}

double Adam::step(Eigen::Ref<Eigen::VectorXd> params, const Eigen::Ref<const Eigen::VectorXd>& grad) {
  if (params.size() != m_.size() || grad.size() != m_.size()) {
    throw std::invalid_argument("Adam::step: parameter count does not match the optimizer");
  }
  const double norm = grad.norm();
  double scale = 1.0;
  if (config_.max_grad_norm > 0.0 && norm > config_.max_grad_norm) scale = config_.max_grad_norm / norm;
  const double b1 = config_.beta1, b2 = config_.beta2;
  ++t_;
  const double c1 = 1.0 - integer_power(b1, t_);  // bias corrections
  const double c2 = 1.0 - integer_power(b2, t_);
  // Element by element as written, on Eigen's packets: the same IEEE operations in the
  // same order per parameter (division and sqrt are correctly rounded in any width).
  const auto g = grad.array() * scale;
  m_.array() = b1 * m_.array() + (1.0 - b1) * g;
  v_.array() = b2 * v_.array() + (1.0 - b2) * g * g;
  params.array() -= config_.learning_rate * (m_.array() / c1) / ((v_.array() / c2).sqrt() + config_.epsilon);
  return norm;
}

void Adam::set_state(const Eigen::VectorXd& m, const Eigen::VectorXd& v, int64_t steps) {
  if (m.size() != m_.size() || v.size() != v_.size() || steps < 0) {
    throw Error("optimizer state has the wrong size");
  }
  m_ = m;
  v_ = v;
  t_ = steps;
}

double integer_power(double x, int64_t n) {
  double result = 1.0;
  while (n > 0) {
    if (n & 1) result *= x;
    x *= x;
    n >>= 1;
  }
  return result;
}

std::string fingerprint(const Eigen::VectorXd& values) {
  uint64_t h = mix64(static_cast<uint64_t>(values.size()));
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    uint64_t bits = 0;
    const double x = values(i);
    std::memcpy(&bits, &x, sizeof bits);
    h = mix64(h ^ bits);
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace debunch
