// Networks and Adam (nn.hpp): forward values, finite-difference gradient checks of every
// layer, orthogonal initialization, one-sample inference, Adam against the hand formula.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/learn/nn.hpp"
#include "debunch/common/random.hpp"

namespace debunch {
namespace {

Mlp random_net(std::vector<int> sizes, uint64_t seed) {
  Mlp net(std::move(sizes));
  Rng rng(seed);
  for (Eigen::Index i = 0; i < net.parameter_count(); ++i) net.parameters()(i) = 0.5 * rng.normal();
  return net;
}

Eigen::MatrixXd random_matrix(Eigen::Index r, Eigen::Index c, uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd m(r, c);
  for (Eigen::Index j = 0; j < c; ++j)
    for (Eigen::Index i = 0; i < r; ++i) m(i, j) = rng.normal();
  return m;
}

TEST(Mlp, LayoutAndParameterCount) {
  Mlp net(3, {64, 64}, 3);
  EXPECT_EQ(net.layers(), 3);
  EXPECT_EQ(net.parameter_count(), 64 * 3 + 64 + 64 * 64 + 64 + 3 * 64 + 3);
  EXPECT_EQ(net.weight_offset(1), 64 * 3 + 64);
  EXPECT_EQ(net.bias_offset(0), 64 * 3);
  EXPECT_THROW(net.set_parameters(Eigen::VectorXd::Zero(5)), Error);
  EXPECT_THROW(Mlp(std::vector<int>{3}), Error);
}

TEST(Mlp, ForwardByHand) {
  // 2 -> 2 (tanh) -> 1: W1 = [[1, 2], [0, -1]], b1 = [0.5, 0], W2 = [[2, -3]], b2 = [0.25].
  // x = (0.1, 0.2): z1 = (0.1 + 0.4 + 0.5, -0.2) = (1, -0.2); a1 = tanh(z1);
  // y = 2 tanh(1) - 3 tanh(-0.2) + 0.25.
  Mlp net(std::vector<int>{2, 2, 1});
  net.weight(0) << 1, 2, 0, -1;
  net.bias(0) << 0.5, 0;
  net.weight(1) << 2, -3;
  net.bias(1) << 0.25;
  Eigen::MatrixXd x(2, 1);
  x << 0.1, 0.2;
  const double expected = 2 * std::tanh(1.0) - 3 * std::tanh(-0.2) + 0.25;
  EXPECT_NEAR(net.forward(x)(0, 0), expected, 1e-15);
  double y = 0.0;
  Mlp::Workspace ws(net);
  net.forward_one(x.data(), &y, ws);
  EXPECT_NEAR(y, expected, 1e-15);
}

// L = sum(C .* y) for a fixed random C, so dL/dy = C; central differences on every
// parameter of every layer and on the input.
TEST(Mlp, BackwardMatchesFiniteDifferences) {
  for (const auto& sizes : {std::vector<int>{3, 5, 4, 2}, std::vector<int>{3, 1}, std::vector<int>{2, 7, 3}}) {
    Mlp net = random_net(sizes, 7);
    const Eigen::MatrixXd x = random_matrix(sizes.front(), 6, 11);
    const Eigen::MatrixXd c = random_matrix(sizes.back(), 6, 13);
    auto loss = [&](const Mlp& n, const Eigen::MatrixXd& in) { return (c.array() * n.forward(in).array()).sum(); };
    Mlp::Cache cache;
    net.forward(x, cache);
    Eigen::VectorXd grad;
    Eigen::MatrixXd dx;
    net.backward(cache, c, grad, &dx);
    const double h = 1e-6;
    for (Eigen::Index i = 0; i < net.parameter_count(); ++i) {
      Mlp plus = net, minus = net;
      plus.parameters()(i) += h;
      minus.parameters()(i) -= h;
      const double fd = (loss(plus, x) - loss(minus, x)) / (2 * h);
      EXPECT_NEAR(grad(i), fd, 1e-7 * (1 + std::fabs(fd))) << "parameter " << i;
    }
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      Eigen::MatrixXd xp = x, xm = x;
      xp(i) += h;
      xm(i) -= h;
      const double fd = (loss(net, xp) - loss(net, xm)) / (2 * h);
      EXPECT_NEAR(dx(i), fd, 1e-7 * (1 + std::fabs(fd))) << "input " << i;
    }
  }
}

TEST(Mlp, OrthogonalInitialization) {
  Mlp net(3, {64, 64}, 3);
  Rng rng(42);
  net.initialize_orthogonal(rng, std::sqrt(2.0), 0.01);
  // 64 x 3: orthonormal columns times sqrt 2; 64 x 64: orthogonal times sqrt 2;
  // 3 x 64: orthonormal rows times 0.01.
  EXPECT_TRUE((net.weight(0).transpose() * net.weight(0)).isApprox(2.0 * Eigen::MatrixXd::Identity(3, 3), 1e-12));
  EXPECT_TRUE((net.weight(1).transpose() * net.weight(1)).isApprox(2.0 * Eigen::MatrixXd::Identity(64, 64), 1e-12));
  EXPECT_TRUE((net.weight(2) * net.weight(2).transpose()).isApprox(1e-4 * Eigen::MatrixXd::Identity(3, 3), 1e-12));
  for (int l = 0; l < 3; ++l) EXPECT_EQ(net.bias(l).cwiseAbs().maxCoeff(), 0.0);
  // The same seed gives the same bits.
  Mlp again(3, {64, 64}, 3);
  Rng rng2(42);
  again.initialize_orthogonal(rng2, std::sqrt(2.0), 0.01);
  EXPECT_EQ(fingerprint(net.parameters()), fingerprint(again.parameters()));
}

TEST(Mlp, OneSampleInferenceMatchesBatch) {
  Mlp net = random_net({3, 64, 64, 3}, 3);
  const Eigen::MatrixXd x = random_matrix(3, 5, 4);
  const Eigen::MatrixXd y = net.forward(x);
  Mlp::Workspace ws(net);
  for (Eigen::Index j = 0; j < x.cols(); ++j) {
    double out[3];
    const Eigen::VectorXd col = x.col(j);
    net.forward_one(col.data(), out, ws);
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(out[d], y(d, j), 1e-13);
  }
}

// Every entry of a product as Eigen's GEBP kernel sums it for the shapes of a 64-unit
// batch (nn.cpp): acc = 0, acc += a(i,k) b(k,j) in k order, then 0 + acc.
Eigen::MatrixXd sequential_product(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  Eigen::MatrixXd c(a.rows(), b.cols());
  for (Eigen::Index j = 0; j < b.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i) {
      volatile double acc = 0.0;  // volatile: one rounding per operation, as in the kernels
      for (Eigen::Index k = 0; k < a.cols(); ++k) {
        const double p = a(i, k) * b(k, j);
        acc = acc + p;
      }
      c(i, j) = 0.0 + acc;
    }
  return c;
}

bool same_bits(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y) {
  return x.rows() == y.rows() && x.cols() == y.cols() &&
         std::memcmp(x.data(), y.data(), sizeof(double) * static_cast<size_t>(x.size())) == 0;
}

// The premise of nn.cpp's kernel: on the shapes training uses (64 hidden units, 3 inputs
// and outputs or 1, minibatches of 256 and whole batches), Eigen's product is the plain
// sequential sum, so a kernel making the same operations gives the same bits.
TEST(Mlp, EigenProductIsTheSequentialSumOnTrainingShapes) {
  for (const auto& [m, k, n] : std::vector<std::array<Eigen::Index, 3>>{
           {64, 64, 256}, {64, 256, 64}, {64, 3, 256}, {64, 1, 256}, {64, 256, 4}, {64, 64, 3840}, {8, 5, 12}}) {
    const Eigen::MatrixXd a = random_matrix(m, k, 11), b = random_matrix(k, n, 12);
    const Eigen::MatrixXd eigen = a * b;
    EXPECT_TRUE(same_bits(eigen, sequential_product(a, b))) << m << "x" << k << " * " << k << "x" << n;
  }
}

// Forward and backward of a batch (the AVX kernel where the CPU has it) give the bits of
// the same formulas written with Eigen's products.
TEST(Mlp, BatchPassesGiveTheBitsOfEigensProducts) {
  for (const std::vector<int>& sizes : {std::vector<int>{3, 64, 64, 3}, std::vector<int>{3, 64, 64, 1},
                                        std::vector<int>{3, 16, 8, 2}}) {
    const Mlp net = random_net(sizes, 5);
    const Eigen::MatrixXd x = random_matrix(3, 256, 6);
    Mlp::Cache cache;
    const Eigen::MatrixXd y = net.forward(x, cache);
    std::vector<Eigen::MatrixXd> a{x};
    for (int l = 0; l < net.layers(); ++l) {
      Eigen::MatrixXd z = net.weight(l) * a.back();
      z.colwise() += net.bias(l);
      if (l + 1 < net.layers()) z = (1.0 - 2.0 / ((2.0 * z.array()).exp() + 1.0)).matrix();
      a.push_back(z);
    }
    EXPECT_TRUE(same_bits(y, a.back()));
    const Eigen::MatrixXd dy = random_matrix(net.outputs(), 256, 7);
    Eigen::VectorXd grad;
    Eigen::MatrixXd dx;
    net.backward(cache, dy, grad, &dx);
    net.backward(cache, dy, grad, &dx);  // a reused cache gives the same again
    Eigen::VectorXd want(net.parameter_count());
    Eigen::MatrixXd delta = dy;
    for (int l = net.layers() - 1; l >= 0; --l) {
      const size_t i = static_cast<size_t>(l);
      want.segment(net.weight_offset(l), net.weight(l).size()) =
          Eigen::Map<const Eigen::VectorXd>(Eigen::MatrixXd(delta * a[i].transpose()).data(), net.weight(l).size());
      want.segment(net.bias_offset(l), net.bias(l).size()) = delta.rowwise().sum();
      const Eigen::MatrixXd back = net.weight(l).transpose() * delta;
      if (l == 0) {
        EXPECT_TRUE(same_bits(dx, back));
      } else {
        delta = (back.array() * (1.0 - a[i].array().square())).matrix();
      }
    }
    EXPECT_TRUE(same_bits(grad, want));
  }
}

TEST(Adam, OneAndTwoStepsByHand) {
  // lr 0.1, b1 0.9, b2 0.999, eps 1e-8. Step 1 with g: m = 0.1 g, v = 0.001 g^2,
  // m_hat = g, v_hat = g^2, so theta -= 0.1 g / (|g| + 1e-8).
  AdamConfig cfg{0.1, 0.9, 0.999, 1e-8, 0.0};
  Adam adam(2, cfg);
  Eigen::VectorXd p(2), g(2);
  p << 1.0, -2.0;
  g << 0.5, -4.0;
  adam.step(p, g);
  EXPECT_NEAR(p(0), 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-15);
  EXPECT_NEAR(p(1), -2.0 + 0.1 * 4.0 / (4.0 + 1e-8), 1e-15);
  // Step 2 with g2: m = 0.9 * 0.1 g + 0.1 g2, v = 0.999 * 0.001 g^2 + 0.001 g2^2,
  // m_hat = m / (1 - 0.81), v_hat = v / (1 - 0.998001).
  Eigen::VectorXd g2(2);
  g2 << 1.0, 2.0;
  const Eigen::VectorXd before = p;
  adam.step(p, g2);
  for (int i = 0; i < 2; ++i) {
    const double m = 0.9 * 0.1 * g(i) + 0.1 * g2(i);
    const double v = 0.999 * 0.001 * g(i) * g(i) + 0.001 * g2(i) * g2(i);
    const double expected = before(i) - 0.1 * (m / 0.19) / (std::sqrt(v / (1 - 0.998001)) + 1e-8);
    EXPECT_NEAR(p(i), expected, 1e-14);
  }
  EXPECT_EQ(adam.steps(), 2);
}

TEST(Adam, GlobalNormClipping) {
  // |g| = 5 > 1: the step uses g / 5. After one step the update is lr * sign(g) either
  // way, so check the moments: m = 0.1 * g / 5.
  AdamConfig cfg{0.1, 0.9, 0.999, 1e-8, 1.0};
  Adam adam(2, cfg);
  Eigen::VectorXd p = Eigen::VectorXd::Zero(2), g(2);
  g << 3.0, 4.0;
  EXPECT_DOUBLE_EQ(adam.step(p, g), 5.0);
  EXPECT_NEAR(adam.first_moment()(0), 0.1 * 0.6, 1e-15);
  EXPECT_NEAR(adam.first_moment()(1), 0.1 * 0.8, 1e-15);
  EXPECT_NEAR(adam.second_moment()(1), 0.001 * 0.64, 1e-15);
}

TEST(Numbers, IntegerPowerAndFingerprint) {
  EXPECT_EQ(integer_power(0.5, 10), std::ldexp(1.0, -10));
  EXPECT_NEAR(integer_power(0.999, 1000), std::pow(0.999, 1000), 1e-14);
  EXPECT_EQ(integer_power(3.0, 0), 1.0);
  Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(10, 0.0, 1.0);
  const std::string f = fingerprint(v);
  EXPECT_EQ(f.size(), 16u);
  v(3) = std::nextafter(v(3), 2.0);  // one bit
  EXPECT_NE(fingerprint(v), f);
}

}  // namespace
}  // namespace debunch
