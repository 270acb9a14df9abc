// Model-predictive control. The horizon problem and its solver.
//
// Model (model.md §2.4 with E[w] for w and 0 for the demand noise): with the leaders frozen,
//   a_{m+1} = dep_m + r_j + E[w_j] + u_k + u_c,  dep_m = y_m + u_b (terminal: max with
//   the scheduled departure),  y_m = a_m + max(0, beta (a_m - A_m(1))) + layover,
// so every arrival is affine in the 3n forces except for the two max(.) kinks, and the
// cost (model.md §2.6) is a sum of squares of affine functions: a convex box-constrained QP
// on each piece.
//
// Solver: projected Newton (Bertsekas 1982) with the exact Hessian of the current piece
// (Gauss-Newton is exact here) and an Armijo search along the projection arc. On one
// piece it finds the box-QP optimum in a few iterations (it identifies the active set,
// then one Newton step is exact); the kinks just change the piece between iterations.
// We wrote it ourselves instead of using NLopt: the problem has 3n (15 at the default
// n = 5) variables and closed-form derivatives, a dense 15x15 Cholesky costs ~1 us, there
// is no dependency to install, and a generic derivative-free or quasi-Newton NLopt
// algorithm would need far more cost evaluations than Newton's 1-4 iterations (1-2 in
// 97% of beijing-line-16's decisions): ~3 us per decision (bench/mpc_bench.cpp). The terminal max(.) makes u_b non-convex at
// the first stop (any hold below the gap to the scheduled departure is free of effect),
// so there we solve both branches exactly and keep the better one.
#include "debunch/control/mpc.hpp"

#include <algorithm>
#include <cmath>
#include <span>

#include "debunch/control/baselines.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/sim/arrival_rules.hpp"

namespace debunch {

namespace {

const Range& range_of(const MpcStage& s, int f) {
  return f == 0 ? s.ranges.hold : (f == 1 ? s.ranges.signal : s.ranges.cruise);
}

// Cost, and (if g != nullptr) gradient and Hessian (dim x dim, row-major) at z.
double evaluate(const MpcProblem& P, const double* z, double* g, double* hs,
                std::vector<double>& ga, double* arrivals) {
  const int n = static_cast<int>(P.stages.size()), dim = 3 * n;
  const RewardWeights& al = P.alpha;
  if (g) {
    std::fill(g, g + dim, 0.0);
    std::fill(hs, hs + dim * dim, 0.0);
    ga.assign(dim, 0.0);  // gradient of the current arrival
  }
  double f = 0.0, a = 0.0;
  for (int m = 0; m < n; ++m) {
    const MpcStage& s = P.stages[m];
    const double b = z[3 * m], k = z[3 * m + 1], c = z[3 * m + 2];
    double y = s.ready, dy = 0.0;  // dy: d y / d a_m
    if (m > 0) {
      const double dwell = s.beta * (a - s.leader);
      y = a + std::max(0.0, dwell) + s.layover;
      dy = 1.0 + (dwell > 0.0 ? s.beta : 0.0);
    }
    const double dep = departure(y, b, s.terminal_rule, s.scheduled_departure);  // model.md §2.4
    const bool binding = s.terminal_rule && y + b < s.scheduled_departure;
    a = dep + s.drive + k + c;
    if (arrivals) arrivals[m] = a;
    const double e = a - s.t_next, d = a - s.reference;
    const MoveCostWeights w = move_cost_weights(al, s.volume_cost);  // Eq. 13, split for the gradient
    const double wb = w.hold, wk = w.signal, wc = w.cruise;
    f += al.schedule * e * e + al.headway * d * d + wb * b * b + wk * k * k + wc * c * c;
    if (!g) continue;
    // d a_{m+1} / d z: through y (unless the terminal rule binds), then u_k and u_c.
    for (int x = 0; x < 3 * m; ++x) ga[x] *= binding ? 0.0 : dy;
    ga[3 * m] = binding ? 0.0 : 1.0;
    ga[3 * m + 1] = 1.0;
    ga[3 * m + 2] = 1.0;
    const double r = 2.0 * (al.schedule * e + al.headway * d), q = 2.0 * (al.schedule + al.headway);
    const int used = 3 * m + 3;
    for (int x = 0; x < used; ++x) {
      g[x] += r * ga[x];
      for (int y2 = 0; y2 < used; ++y2)
        hs[x * dim + y2] += q * ga[x] * ga[y2];
    }
    g[3 * m] += 2.0 * wb * b;
    g[3 * m + 1] += 2.0 * wk * k;
    g[3 * m + 2] += 2.0 * wc * c;
    hs[(3 * m) * dim + 3 * m] += 2.0 * wb;
    hs[(3 * m + 1) * dim + 3 * m + 1] += 2.0 * wk;
    hs[(3 * m + 2) * dim + 3 * m + 2] += 2.0 * wc;
  }
  return f;
}

// Solves A x = r in place for the symmetric positive definite A (size n, row-major),
// by Cholesky. A tiny ridge keeps it definite when some control weights are zero.
void cholesky_solve(std::vector<double>& A, std::vector<double>& r, int n) {
  for (int i = 0; i < n; ++i) A[i * n + i] += 1e-10;
  for (int j = 0; j < n; ++j) {
    double d = A[j * n + j];
    for (int p = 0; p < j; ++p) d -= A[j * n + p] * A[j * n + p];
    d = std::sqrt(std::max(d, 1e-300));
    A[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double s = A[i * n + j];
      for (int p = 0; p < j; ++p) s -= A[i * n + p] * A[j * n + p];
      A[i * n + j] = s / d;
    }
  }
  for (int i = 0; i < n; ++i) {  // L y = r
    double s = r[i];
    for (int p = 0; p < i; ++p) s -= A[i * n + p] * r[p];
    r[i] = s / A[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {  // L^T x = y
    double s = r[i];
    for (int p = i + 1; p < n; ++p) s -= A[p * n + i] * r[p];
    r[i] = s / A[i * n + i];
  }
}

MpcSolution projected_newton(const MpcProblem& P, const MpcOptions& o) {
  const int n = static_cast<int>(P.stages.size()), dim = 3 * n;
  std::vector<double> lo(dim), hi(lo), z(lo), g(lo), zt(lo), d(lo), ga;
  std::vector<double> hs((dim * dim)), red, rhs;
  std::vector<int> free_set;
  for (int x = 0; x < dim; ++x) {
    const Range& r = range_of(P.stages[x / 3], x % 3);
    lo[x] = r.lo;
    hi[x] = r.hi;
    z[x] = r.clip(0.0);  // start from "no control"
  }
  auto project = [&](std::vector<double>& v) {
    for (int x = 0; x < dim; ++x) v[x] = std::clamp(v[x], lo[x], hi[x]);
  };
  MpcSolution sol;
  double f = evaluate(P, z.data(), g.data(), hs.data(), ga, nullptr);
  for (; sol.iterations < o.max_iterations; ++sol.iterations) {
    double pg = 0.0;  // projected-gradient norm: first-order optimality on the box
    for (int x = 0; x < dim; ++x) pg = std::max(pg, std::fabs(z[x] - std::clamp(z[x] - g[x], lo[x], hi[x])));
    if (pg < o.tolerance) break;
    // Bertsekas' epsilon-active set: variables at a bound that the gradient pushes out.
    const double eps = std::min(1e-6, pg);
    free_set.clear();
    for (int x = 0; x < dim; ++x) {
      const bool at_lo = z[x] <= lo[x] + eps && g[x] > 0.0, at_hi = z[x] >= hi[x] - eps && g[x] < 0.0;
      if (lo[x] < hi[x] && !at_lo && !at_hi) free_set.push_back(x);
    }
    const int nf = static_cast<int>(free_set.size());
    std::fill(d.begin(), d.end(), 0.0);
    if (nf > 0) {
      red.assign(nf * nf, 0.0);
      rhs.assign(nf, 0.0);
      for (int a = 0; a < nf; ++a) {
        rhs[a] = -g[free_set[a]];
        for (int b = 0; b < nf; ++b)
          red[a * nf + b] = hs[free_set[a] * dim + free_set[b]];
      }
      cholesky_solve(red, rhs, nf);
      for (int a = 0; a < nf; ++a) d[free_set[a]] = rhs[a];
    }
    // Armijo along the projection arc; if the Newton arc fails, a scaled gradient arc.
    bool accepted = false;
    for (int attempt = 0; attempt < 2 && !accepted; ++attempt) {
      if (attempt == 1)
        for (int x = 0; x < dim; ++x)
          d[x] = -g[x] / std::max(hs[x * dim + x], 1e-12);
      double step = 1.0;
      for (int ls = 0; ls < 40; ++ls, step *= 0.5) {
        for (int x = 0; x < dim; ++x) zt[x] = z[x] + step * d[x];
        project(zt);
        double decrease = 0.0;
        for (int x = 0; x < dim; ++x) decrease += g[x] * (zt[x] - z[x]);
        const double ft = evaluate(P, zt.data(), nullptr, nullptr, ga, nullptr);
        if (decrease < 0.0 && ft <= f + 1e-4 * decrease) {
          accepted = true;
          break;
        }
      }
    }
    if (!accepted) break;  // no descent left at this precision
    z.swap(zt);
    f = evaluate(P, z.data(), g.data(), hs.data(), ga, nullptr);
  }
  sol.cost = f;
  sol.plan.resize(n);
  for (int m = 0; m < n; ++m) sol.plan[m] = {z[3 * m], z[3 * m + 1], z[3 * m + 2]};
  return sol;
}

}  // namespace

double mpc_cost(const MpcProblem& P, const std::vector<Forces>& plan, std::vector<double>* arrivals) {
  std::vector<double> z, ga;
  for (const Forces& u : plan) z.insert(z.end(), {u.hold, u.signal, u.cruise});
  if (arrivals) arrivals->resize(plan.size());
  return evaluate(P, z.data(), nullptr, nullptr, ga, arrivals ? arrivals->data() : nullptr);
}

MpcSolution solve_mpc(const MpcProblem& P, const MpcOptions& o) {
  if (P.stages.empty()) return {};
  const MpcStage& s0 = P.stages.front();
  const double gap = s0.scheduled_departure - s0.ready;  // hold that the terminal rule gives free
  if (!s0.terminal_rule || gap <= s0.ranges.hold.lo || s0.ranges.hold.lo == s0.ranges.hold.hi)
    return projected_newton(P, o);
  // Branch A: wait for the scheduled departure (u_b = its least value). Branch B: hold
  // past it, u_b >= gap, where the max(.) is inactive and the cost smooth.
  MpcProblem A = P;
  A.stages.front().ranges.hold.hi = A.stages.front().ranges.hold.lo;
  MpcSolution best = projected_newton(A, o);
  if (gap < s0.ranges.hold.hi) {
    MpcProblem B = P;
    B.stages.front().ranges.hold.lo = gap;
    MpcSolution other = projected_newton(B, o);
    other.iterations += best.iterations;
    if (other.cost < best.cost) best = other;
  }
  return best;
}

namespace {
// The earlier arrivals (most recent first, at most k) that bus `self` will find at visit
// `v` when it arrives there around `nominal`: those already recorded, and the other
// buses' next arrivals there predicted from their last known ones (not before `now`:
// they have not happened yet). Returns how many earlier arrivals exist in all (for k').
int leaders_at(const CorridorHistory& sim, int self, int v, double nominal, double now, int k,
               std::vector<double>& out) {
  const Schedule& sch = sim.schedule();
  const int n = sch.stations(), last = sch.visits_per_bus() - 1, j = v % n;
  const std::span<const int> last_visits = sim.last_visits();
  out.clear();
  for (int b = 0; b < sch.scenario().buses; ++b) {
    if (b == self) continue;
    const int q = last_visits[static_cast<size_t>(b)];
    int vb = q + 1 + ((j - (q + 1) % n) % n + n) % n;  // next visit to station j
    if (j == 0 && vb == 0) vb = n;                       // returns are kept apart (model.md §2.4)
    if (vb > last) continue;
    const double t = std::max(now, predicted_arrival(sim, b, vb));
    if (t < nominal) out.push_back(t);
  }
  std::sort(out.begin(), out.end(), std::greater<>());
  const std::vector<double>& known = sim.arrivals_at(v);  // oldest first, all in the past
  const int count = static_cast<int>(out.size() + known.size());
  for (auto it = known.rbegin(); it != known.rend() && static_cast<int>(out.size()) < k; ++it)
    out.push_back(*it);
  if (static_cast<int>(out.size()) > k) out.resize(k);
  return count;
}
}  // namespace

MpcProblem mpc_problem(const DecisionContext& c, int horizon, const std::vector<double>& expected_delay) {
  const CorridorHistory& sim = *c.history;
  const Schedule& sch = *c.schedule;
  const Scenario& s = sch.scenario();
  const int n = sch.stations(), last = sch.visits_per_bus() - 1;
  const int k = sim.options().downstream;
  const StrategyMask& mask = sim.options().mask;
  const double H = s.headway;
  MpcProblem P;
  P.headway = H;
  P.alpha = s.reward;
  const int stages = std::max(0, std::min(horizon, last - c.visit));
  std::vector<double> prev;
  double leader = 0.0;  // A(1) at the stage's own visit, from the previous stage
  for (int m = 0; m < stages; ++m) {
    const int v = c.visit + m, j = v % n;
    const Station& st = s.stations[j];
    MpcStage g;
    g.ready = c.ready;
    g.beta = st.demand_rate;
    g.leader = leader;
    g.layover = layover(sch, j);                 // the arrival rules (arrival_rules.hpp)
    g.terminal_rule = holds_to_schedule(s, j);
    g.scheduled_departure = sch.departure(c.bus, v);
    g.ranges = sch.ranges(j);
    if (!mask.hold) g.ranges.hold = {0.0, 0.0};
    if (!mask.signal) g.ranges.signal = {0.0, 0.0};
    if (!mask.cruise) g.ranges.cruise = {0.0, 0.0};
    g.volume_cost = st.volume_cost;
    g.drive = st.run_time + expected_delay[j];
    g.t_next = sch.arrival(c.bus, v + 1);
    // The frozen order: who is ahead at visit v + 1 if this bus keeps its deviation.
    const double nominal = c.time + (g.t_next - c.scheduled_arrival);
    const int count = leaders_at(sim, c.bus, v + 1, nominal, c.time, k, prev);
    const int kk = std::min(k, count);
    g.reference = g.t_next;  // k' = 0: d~ = e against the dummy
    leader = g.t_next - H;   // the dummy's A(1): h = H + e
    if (kk > 0) {
      g.reference = 0.0;
      for (int q = 1; q <= kk; ++q)
        g.reference += std::ldexp(1.0, q < kk ? -q : -(kk - 1)) * (prev[q - 1] + q * H);
      leader = prev.front();
    }
    P.stages.push_back(g);
  }
  return P;
}

Forces ModelPredictive::decide(const DecisionContext& c) {
  if (expected_delay_.empty()) {
    const DisturbanceModel model(*c.schedule);
    for (int j = 0; j < c.schedule->stations(); ++j) expected_delay_.push_back(model.delay_mean(j));
  }
  last_ = solve_mpc(mpc_problem(c, options_.horizon, expected_delay_), options_);
  if (last_.plan.empty()) return {};
  const Forces& u = last_.plan.front();  // apply the first move; re-plan at the next stop
  return {c.ranges->hold.clip(u.hold), c.ranges->signal.clip(u.signal), c.ranges->cruise.clip(u.cruise)};
}

}  // namespace debunch
