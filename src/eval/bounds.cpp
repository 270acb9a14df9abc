// The clairvoyant bound.
//
// Problem. Variables: u = (u_b, u_k, u_c) for every move of every bus, in the boxes of
// model.md §2.5 (3 M L N variables; 2280 on beijing-line-16). With the bus order at every
// station frozen to the timetable's, model.md §2.4 becomes a fixed computation graph over the
// arrivals a_p^i, walked in scheduled-time order:
//   h = a - a_pred (the frozen leader, or H + e for the dummy),  D = max(0, beta~ h),
//   dep = a + D (+ R) + u_b (terminal: max with the scheduled departure),
//   a_next = dep + r_j + u_k + u_c + w   (w and delta-beta from the trace),
// so the arrivals are affine in u except for the max(0, .) of the dwell (inactive unless
// the frozen order is violated) and the terminal max, and the total cost of model.md §2.6 is
// a convex quadratic of u on each of those pieces.
//
// Solver. On a piece this is a convex box-constrained QP. In the forces alone it is
// badly conditioned (spectral projected gradient needed 20000 iterations, 2 s, for 6
// digits on beijing-line-16; projected Newton-CG stalled under terminal = "layover",
// where nothing resets deviations and the sensitivity of late arrivals to early forces
// grows like the bunching instability). Written in the arrivals and the forces together,
// the dynamics as one sparse equality per move, it is well conditioned and sparse:
// solve_piece runs Mehrotra's primal-dual interior point method with a sparse Cholesky
// factorization per iteration (~10-15 iterations). Start: the forces `mpc` applies on the
// trace. If the optimum lies on other pieces (a terminal rule or a dwell clamp switched),
// the QP of the new pieces is solved again, keeping the best. Limits: the order is
// frozen; at a terminal where a bus is early, a hold below the gap to the scheduled
// departure has no effect and the solver keeps the branch its pieces reach (no hold past
// the gap unless a re-solve switches to it): there the result is an upper estimate.
//
// Size. Per iteration one sparse SPD factorization over the M L N arrivals, O(k^2) entries
// per row (AMD ordering, the fill of a bus x visit grid): ~60 ms for beijing-line-16
// (760 moves, 2280 forces); near-linear growth, so 10^4-10^5 moves are practical.
#include "debunch/sim/arrival_rules.hpp"
#include "debunch/eval/bounds.hpp"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/control/mpc.hpp"

namespace debunch {

namespace {

struct Model {
  const Schedule& sch;
  const Trace& tr;
  int k, buses, visits, moves, n;
  double H;
  std::vector<int> topo;     // node ids (bus * visits + visit) in frozen order
  std::vector<int> pred;     // [id * k + m]: the m+1-th previous arrival, frozen
  std::vector<int> count;    // number of previous arrivals (for k')
  std::vector<double> lo, hi;
  // Scratch of one evaluation.
  std::vector<double> a, abar, e, dt, slope;
  std::vector<char> bind;

  Model(const Schedule& s, const Trace& t, const SimulationOptions& o)
      : sch(s), tr(t), k(o.downstream), buses(s.scenario().buses), visits(s.visits_per_bus()),
        moves(visits - 1), n(s.stations()), H(s.scenario().headway) {
    const int nodes = buses * visits;
    topo.resize(nodes);
    std::iota(topo.begin(), topo.end(), 0);
    auto key = [&](int id) { return sch.arrival(id / visits, id % visits); };
    std::stable_sort(topo.begin(), topo.end(), [&](int x, int y) {
      return key(x) < key(y) || (key(x) == key(y) && x / visits < y / visits);
    });
    // Previous arrivals per group: station j > 0, first trips at 0, returns at 0 (model.md §2.4).
    std::vector<std::vector<int>> groups(n + 1);
    pred.assign(nodes * k, -1);
    count.assign(nodes, 0);
    for (int id : topo) {
      const int p = id % visits, j = p % n;
      std::vector<int>& g = groups[j != 0 ? j : (p == 0 ? 0 : n)];
      count[id] = static_cast<int>(g.size());
      for (int m = 0; m < k && m < count[id]; ++m) pred[id * k + m] = g[g.size() - 1 - m];
      g.push_back(id);
    }
    const StrategyMask& mask = o.mask;
    lo.resize(3 * buses * moves);
    hi.resize(lo.size());
    for (int i = 0; i < buses; ++i)
      for (int p = 0; p < moves; ++p) {
        const SegmentRanges& r = sch.ranges(p % n);
        const Range rs[3] = {mask.hold ? r.hold : Range{}, mask.signal ? r.signal : Range{},
                             mask.cruise ? r.cruise : Range{}};
        for (int f = 0; f < 3; ++f) {
          lo[3 * (i * moves + p) + f] = rs[f].lo;
          hi[3 * (i * moves + p) + f] = rs[f].hi;
        }
      }
    for (auto* v : {&a, &abar, &e, &dt, &slope}) v->resize(nodes);
    bind.resize(nodes);
  }

  double weight(int m, int kk) const { return std::ldexp(1.0, m < kk ? -m : -(kk - 1)); }  // Eq. 10

  // Forward pass: the total cost at z; records the pieces (dwell slope, terminal binding)
  // and the residuals e, d~ that adjoint() linearizes around.
  double forward(const std::vector<double>& z) {
    const Scenario& s = sch.scenario();
    const RewardWeights& al = s.reward;
    double f = 0.0;
    for (int id : topo) {
      const int i = id / visits, p = id % visits, j = p % n;
      if (p == 0) a[id] = sch.arrival(i, 0);
      const double ev = a[id] - sch.arrival(i, p);
      const int kk = std::min(k, count[id]);
      if (p >= 1) {
        double d = ev;
        if (kk > 0) {
          d = a[id];
          for (int m = 1; m <= kk; ++m) d -= weight(m, kk) * (a[pred[id * k + m - 1]] + m * H);
        }
        e[id] = ev;
        dt[id] = d;
        f += al.schedule * ev * ev + al.headway * d * d;
      }
      if (p == moves) continue;
      const Station& st = s.stations[j];
      const size_t x = tr.index(i, p);
      const double beta = st.demand_rate + tr.demand_noise[x];
      const double h = count[id] > 0 ? a[id] - a[pred[id * k]] : H + ev;
      const double dwell = beta * h;
      slope[id] = dwell > 0.0 ? beta : 0.0;
      const double ready = a[id] + std::max(0.0, dwell) + layover(sch, j);  // the arrival rules
      const double* u = &z[3 * (i * moves + p)];
      const bool holds = holds_to_schedule(s, j);
      bind[id] = holds && ready + u[0] < sch.departure(i, p);
      const double dep = departure(ready, u[0], holds, sch.departure(i, p));  // model.md §2.4
      a[id + 1] = dep + st.run_time + u[1] + u[2] + tr.delay[x];
      const MoveCostWeights w = move_cost_weights(al, st.volume_cost);  // Eq. 13, split for the gradient
      f += w.hold * u[0] * u[0] + w.signal * u[1] * u[1] + w.cruise * u[2] * u[2];
    }
    return f;
  }

  // Reverse (adjoint) pass on the current pieces: g = J^T (2 al_1 se + 2 al_2 sd) + 2 W u,
  // J = d arrivals / d forces; with se = e, sd = d~ and u = z it is the gradient.
  void adjoint(const std::vector<double>& se, const std::vector<double>& sd,
               const std::vector<double>& u, std::vector<double>& g) {
    const Scenario& s = sch.scenario();
    const RewardWeights& al = s.reward;
    std::fill(abar.begin(), abar.end(), 0.0);
    for (auto it = topo.rbegin(); it != topo.rend(); ++it) {
      const int id = *it, i = id / visits, p = id % visits;
      if (p < moves) {
        const double an = abar[id + 1];  // complete: every later node is done
        const int x = 3 * (i * moves + p);
        g[x] = (bind[id] ? 0.0 : an) + 2.0 * al.hold * u[x];
        g[x + 1] = an + 2.0 * move_cost_weights(al, s.stations[p % n].volume_cost).signal * u[x + 1];
        g[x + 2] = an + 2.0 * al.cruise * u[x + 2];
        if (!bind[id]) {
          abar[id] += an * (1.0 + slope[id]);
          if (count[id] > 0) abar[pred[id * k]] -= an * slope[id];
        }
      }
      if (p >= 1) {
        abar[id] += 2.0 * (al.schedule * se[id] + al.headway * sd[id]);
        const int kk = std::min(k, count[id]);
        for (int m = 1; m <= kk; ++m) abar[pred[id * k + m - 1]] -= 2.0 * al.headway * sd[id] * weight(m, kk);
      }
    }
  }

  double projected_gradient(const std::vector<double>& z, const std::vector<double>& g) const {
    double pg = 0.0;
    for (size_t x = 0; x < z.size(); ++x) pg = std::max(pg, std::fabs(z[x] - std::clamp(z[x] - g[x], lo[x], hi[x])));
    return pg;
  }
};

// The QP of the current pieces (Model::forward's slopes and bindings) in deviations
// x = a - t of the arrivals p >= 1 (x = 0 at the dispatch) and the forces u:
//   min 1/2 x'Hx + g'x + 1/2 u'Du  s.t.  L x - B u = c,  lo <= u <= hi,
// one row of L (unit diagonal, -(1+slope) on the bus's arrival, +slope on its leader's)
// and B (1 - bind, 1, 1) per move. Mehrotra's primal-dual interior point; each step
// eliminates u and the multipliers (B Sigma^-1 B' is diagonal), leaving the sparse SPD
// system (H + L' M^-1 L) dx = r over the arrivals, solved by sparse Cholesky (AMD).
std::vector<double> solve_piece(Model& m, const std::vector<double>& start, int max_iterations,
                                double tolerance, int& iterations) {
  using Sparse = Eigen::SparseMatrix<double>;
  const Scenario& s = m.sch.scenario();
  const RewardWeights& al = s.reward;
  const int na = m.buses * m.moves, nu = 3 * na;
  auto var = [&](int id) { return id / m.visits * m.moves + id % m.visits - 1; };  // -1: dispatch
  std::vector<Eigen::Triplet<double>> lt, ht;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(na), c(na);
  std::vector<double> bc(nu), dg(nu);
  for (int id : m.topo) {
    const int i = id / m.visits, p = id % m.visits, j = p % m.n, x = var(id);
    const double t = m.sch.arrival(i, p);
    if (p >= 1) {  // 2 al_1 x^2 ... : e = x; d~ = x - sum w_m x_Pm + (t - sum w_m (t_Pm + m H))
      ht.emplace_back(x, x, 2.0 * al.schedule);
      const int kk = std::min(m.k, m.count[id]);
      std::vector<std::pair<int, double>> row{{x, 1.0}};
      double c_d = 0.0;
      for (int q = 1; q <= kk; ++q) {
        const int P = m.pred[id * m.k + q - 1];
        row.emplace_back(var(P), -m.weight(q, kk));
        c_d -= m.weight(q, kk) * (m.sch.arrival(P / m.visits, P % m.visits) - t + q * m.H);
      }
      for (auto [xa, wa] : row) {
        g[xa] += 2.0 * al.headway * c_d * wa;
        for (auto [xb, wb] : row) ht.emplace_back(xa, xb, 2.0 * al.headway * wa * wb);
      }
    }
    if (p == m.moves) continue;
    const int v = i * m.moves + p;  // the move, and the index of the arrival it makes
    const double on = m.bind[id] ? 0.0 : 1.0, sl = m.slope[id];
    const Station& st = s.stations[j];
    const size_t w = m.tr.index(i, p);
    double rhs = -m.sch.arrival(i, p + 1) + st.run_time + m.tr.delay[w] +
                 (m.bind[id] ? m.sch.departure(i, p) : 0.0);
    double base = t + layover(m.sch, j);
    lt.emplace_back(v, v, 1.0);
    if (p >= 1) lt.emplace_back(v, x, -on * (1.0 + sl));
    const int P = m.count[id] > 0 ? m.pred[id * m.k] : -1;
    base += P < 0 ? sl * m.H : sl * (t - m.sch.arrival(P / m.visits, P % m.visits));  // dummy: H + e
    if (P >= 0 && P % m.visits >= 1) lt.emplace_back(v, var(P), on * sl);
    c[v] = rhs + on * base;
    const double bv[3] = {on, 1.0, 1.0}, dv[3] = {2.0 * al.hold, 2.0 * move_cost_weights(al, st.volume_cost).signal, 2.0 * al.cruise};
    for (int f = 0; f < 3; ++f) {
      bc[3 * v + f] = bv[f];
      dg[3 * v + f] = dv[f];
      if (m.lo[3 * v + f] == m.hi[3 * v + f]) c[v] += bv[f] * m.lo[3 * v + f];  // fixed force
    }
  }
  Sparse L(na, na), Hs(na, na);
  L.setFromTriplets(lt.begin(), lt.end());
  Hs.setFromTriplets(ht.begin(), ht.end());  // duplicates are summed
  const Sparse Lt = L.transpose();
  std::vector<char> fr(nu);
  Eigen::VectorXd u(nu), zl(nu), zu(nu), lam = Eigen::VectorXd::Zero(na), x(na);
  for (int q = 0; q < nu; ++q) {
    const double lo = m.lo[q], hi = m.hi[q], span = hi - lo;
    fr[q] = span > 0.0;
    u[q] = fr[q] ? std::clamp(start[q], lo + 0.1 * span, hi - 0.1 * span) : lo;
    zl[q] = zu[q] = fr[q] ? 1.0 : 0.0;
  }
  m.forward(std::vector<double>(u.data(), u.data() + nu));  // arrivals of the start (same pieces
  for (int id : m.topo)                                     // up to the interior push)
    if (id % m.visits >= 1) x[var(id)] = m.a[id] - m.sch.arrival(id / m.visits, id % m.visits);
  auto Bmul = [&](const Eigen::VectorXd& y) {  // B y, per move
    Eigen::VectorXd out(na);
    for (int v = 0; v < na; ++v) out[v] = bc[3 * v] * y[3 * v] * fr[3 * v] + y[3 * v + 1] * fr[3 * v + 1] + y[3 * v + 2] * fr[3 * v + 2];
    return out;
  };
  Eigen::SimplicialLDLT<Sparse> chol;
  Eigen::VectorXd sig(nu), minv(na), ru(nu), ra(na), re(na), du(nu), dzl(nu), dzu(nu), dx(na), dlam(na);
  int free_count = 0;
  for (char f : fr) free_count += f;
  for (iterations = 0; iterations < max_iterations && free_count > 0; ++iterations) {
    double mu = 0.0;
    for (int q = 0; q < nu; ++q)
      if (fr[q]) mu += (u[q] - m.lo[q]) * zl[q] + (m.hi[q] - u[q]) * zu[q];
    mu /= 2.0 * free_count;
    for (int q = 0; q < nu; ++q) ru[q] = fr[q] ? dg[q] * u[q] - bc[q] * lam[q / 3] - zl[q] + zu[q] : 0.0;
    ra = Hs * x + g + Lt * lam;
    re = L * x - Bmul(u) - c;
    if (mu < tolerance && ru.lpNorm<Eigen::Infinity>() < tolerance &&
        ra.lpNorm<Eigen::Infinity>() < tolerance && re.lpNorm<Eigen::Infinity>() < tolerance) break;
    for (int q = 0; q < nu; ++q)
      sig[q] = fr[q] ? dg[q] + zl[q] / (u[q] - m.lo[q]) + zu[q] / (m.hi[q] - u[q]) : 1.0;
    for (int v = 0; v < na; ++v) {
      double mv = 0.0;
      for (int f = 0; f < 3; ++f) mv += fr[3 * v + f] ? bc[3 * v + f] * bc[3 * v + f] / sig[3 * v + f] : 0.0;
      minv[v] = 1.0 / std::max(mv, 1e-12);  // a move with no free force: the row is exact
    }
    const Sparse K = Hs + Lt * minv.asDiagonal() * L;
    chol.compute(K);
    auto direction = [&](const Eigen::VectorXd& rcl, const Eigen::VectorXd& rcu) {
      Eigen::VectorXd rhat(nu);
      for (int q = 0; q < nu; ++q)
        rhat[q] = fr[q] ? (ru[q] + rcl[q] / (u[q] - m.lo[q]) - rcu[q] / (m.hi[q] - u[q])) / sig[q] : 0.0;
      const Eigen::VectorXd t1 = Bmul(rhat) + re;
      dx = chol.solve(-ra - Lt * (minv.asDiagonal() * t1));
      dlam = minv.asDiagonal() * (L * dx + t1);
      for (int q = 0; q < nu; ++q) {
        if (!fr[q]) { du[q] = dzl[q] = dzu[q] = 0.0; continue; }
        du[q] = bc[q] * dlam[q / 3] / sig[q] - rhat[q];
        dzl[q] = (-rcl[q] - zl[q] * du[q]) / (u[q] - m.lo[q]);
        dzu[q] = (-rcu[q] + zu[q] * du[q]) / (m.hi[q] - u[q]);
      }
    };
    auto max_step = [&]() {
      double step = 1.0;
      for (int q = 0; q < nu; ++q) {
        if (!fr[q]) continue;
        if (du[q] < 0) step = std::min(step, -(u[q] - m.lo[q]) / du[q]);
        if (du[q] > 0) step = std::min(step, (m.hi[q] - u[q]) / du[q]);
        if (dzl[q] < 0) step = std::min(step, -zl[q] / dzl[q]);
        if (dzu[q] < 0) step = std::min(step, -zu[q] / dzu[q]);
      }
      return step;
    };
    Eigen::VectorXd rcl(nu), rcu(nu);
    for (int q = 0; q < nu; ++q)
      rcl[q] = fr[q] ? (u[q] - m.lo[q]) * zl[q] : 0.0, rcu[q] = fr[q] ? (m.hi[q] - u[q]) * zu[q] : 0.0;
    direction(rcl, rcu);  // affine scaling (predictor)
    const double a_aff = max_step();
    double mu_aff = 0.0;
    for (int q = 0; q < nu; ++q)
      if (fr[q]) mu_aff += (u[q] - m.lo[q] + a_aff * du[q]) * (zl[q] + a_aff * dzl[q]) +
                           (m.hi[q] - u[q] - a_aff * du[q]) * (zu[q] + a_aff * dzu[q]);
    mu_aff /= 2.0 * free_count;
    const double sigma = std::pow(mu_aff / mu, 3.0);
    for (int q = 0; q < nu; ++q)
      if (fr[q]) {  // Mehrotra's corrector
        rcl[q] += du[q] * dzl[q] - sigma * mu;
        rcu[q] += -du[q] * dzu[q] - sigma * mu;
      }
    direction(rcl, rcu);
    const double step = std::min(1.0, 0.99 * max_step());
    u += step * du, zl += step * dzl, zu += step * dzu, x += step * dx, lam += step * dlam;
  }
  std::vector<double> out(u.data(), u.data() + nu);
  for (int q = 0; q < nu; ++q) {  // snap what the barrier left a hair inside its bound
    if (out[q] - m.lo[q] < 1e-9) out[q] = m.lo[q];
    if (m.hi[q] - out[q] < 1e-9) out[q] = m.hi[q];
  }
  return out;
}

}  // namespace

ClairvoyantResult clairvoyant(const Schedule& schedule, const Trace& trace, SimulationOptions options,
                              const ClairvoyantOptions& solver) {
  const Scenario& sc = schedule.scenario();
  if (trace.buses != sc.buses || trace.moves != schedule.visits_per_bus() - 1)
    throw Error("clairvoyant: the trace does not fit the scenario");
  if (options.downstream < 1) throw Error("downstream buses k must be at least 1");
  Model model(schedule, trace, options);
  const size_t dim = model.lo.size();
  // Start from the forces `mpc` applies on this trace (a plan without bunching, so the
  // frozen order holds and the dwell kinks are inactive from the first iteration).
  std::vector<Forces> start = solver.start;
  if (start.empty()) {
    ModelPredictive mpc;
    for (const VisitRecord& r : simulate(schedule, trace, mpc, options))
      if (r.has_move) start.push_back(r.u);
  }
  if (start.size() * 3 != dim) throw Error("clairvoyant: the start plan does not fit the scenario");
  std::vector<double> z(dim);
  for (size_t v = 0; v < start.size(); ++v) {
    const double u[3] = {start[v].hold, start[v].signal, start[v].cruise};
    for (size_t f = 0; f < 3; ++f) z[3 * v + f] = std::clamp(u[f], model.lo[3 * v + f], model.hi[3 * v + f]);
  }
  ClairvoyantResult res;
  double f = model.forward(z);
  res.initial_cost = f;
  // Solve the QP of the start's pieces; if its solution lies on other pieces (a terminal
  // rule or a dwell kink switched), solve again there; keep the best plan.
  std::vector<char> bind = model.bind;
  std::vector<double> slope = model.slope;
  for (res.pieces = 0; res.pieces < solver.max_pieces;) {
    int its = 0;
    std::vector<double> zn = solve_piece(model, z, solver.max_iterations, solver.tolerance, its);
    res.iterations += its;
    ++res.pieces;
    const double fn = model.forward(zn);
    const bool same = model.bind == bind && model.slope == slope;
    if (fn < f) f = fn, z = zn;
    if (same) break;
    bind = model.bind, slope = model.slope;
  }
  std::vector<double> g(dim);
  f = model.forward(z);
  model.adjoint(model.e, model.dt, z, g);
  res.projected_gradient = model.projected_gradient(z, g);
  res.model_cost = f;
  // Replay the plan through the simulator: the cost a clairvoyant controller gets.
  const int moves = model.moves;
  res.plan.resize(static_cast<size_t>(sc.buses) * static_cast<size_t>(moves));
  for (size_t v = 0; v < res.plan.size(); ++v) res.plan[v] = {z[3 * v], z[3 * v + 1], z[3 * v + 2]};
  PlannedForces planned(res.plan, moves);
  Simulation sim(schedule, options);
  run(sim, trace, planned);
  res.cost = 0.0;
  for (const VisitRecord& r : sim.records()) res.cost += r.has_move ? r.cost : 0.0;
  // The frozen order held if every arrival follows its frozen predecessor in event order.
  res.order_kept = true;
  for (int id : model.topo) {
    const int p0 = model.pred[static_cast<size_t>(id) * static_cast<size_t>(model.k)];
    if (p0 < 0) continue;
    const double ta = sim.record(id / model.visits, id % model.visits).arrival;
    const double tb = sim.record(p0 / model.visits, p0 % model.visits).arrival;
    if (tb > ta || (tb == ta && p0 / model.visits > id / model.visits)) res.order_kept = false;
  }
  return res;
}

double clairvoyant_cost(const Schedule& schedule, const Trace& trace, SimulationOptions options) {
  // The bound plans with the paper's dwell beta~ h; in passenger mode the dwell follows the
  // queues (model.md §9), which its optimisation does not model, so it would bound another line.
  const Scenario& sc = schedule.scenario();
  if (sc.passengers)
    throw Error((sc.source.empty() ? sc.name : sc.source) +
                ": the clairvoyant bound is not defined in passenger mode ([passengers]): its "
                "dwell model is the paper's beta~ h, not the riders' (model.md §9)");
  return clairvoyant(schedule, trace, options).cost;
}

std::vector<BoundRow> bound_table(const Schedule& schedule, const Trace& trace,
                                  const std::vector<NamedController>& controllers, SimulationOptions base) {
  std::vector<BoundRow> rows;
  for (const NamedController& named : controllers) {
    auto ctl = named.make();
    const Measures m = measure(schedule, simulate(schedule, trace, *ctl, base));
    rows.push_back({named.name, m[measure_index("total_cost")]});
  }
  rows.push_back({"clairvoyant", clairvoyant_cost(schedule, trace, base)});
  return rows;
}

std::string bound_csv(const std::vector<BoundRow>& rows) {
  std::string csv = "controller,total_cost\n";
  for (const BoundRow& r : rows) csv += r.controller + "," + format_double(r.total_cost) + "\n";
  return csv;
}

}  // namespace debunch
