// The clairvoyant bound (issue 5(b)).
//
// Problem. Variables: u = (u_b, u_k, u_c) for every move of every bus, in the boxes of
// SPEC 2.5 (3 M L N variables; 2280 on beijing-line-16). With the bus order at every
// station frozen to the timetable's, SPEC 2.4 becomes a fixed computation graph over the
// arrivals a_p^i, walked in scheduled-time order:
//   h = a - a_pred (the frozen leader, or H + e for the dummy),  D = max(0, beta~ h),
//   dep = a + D (+ R) + u_b (terminal: max with the scheduled departure),
//   a_next = dep + r_j + u_k + u_c + w   (w and delta-beta from the trace),
// so the arrivals are affine in u except for the max(0, .) of the dwell (inactive unless
// the frozen order is violated) and the terminal max, and the total cost of SPEC 2.6 is
// a convex quadratic of u on each of those pieces.
//
// Solver. Projected Newton-CG (Bertsekas 1982, two-metric projection, with truncated
// conjugate gradients as in Lin & More 1999 / TRON): at each iteration the variables at a
// bound that the gradient pushes outward are fixed, the Newton system of the others is
// solved by CG with exact Hessian-vector products, and an Armijo search runs along the
// projection arc (falling back to the gradient arc). Start: u = 0 ("no control"). Every
// product is exact and cheap: the gradient is one forward and one reverse (adjoint) pass
// over the graph, a Hessian-vector product one tangent and one reverse pass, each
// O(M L N k). A dense Newton step would need the 3MLN-square Hessian (2280^2 on
// beijing-line-16, ~4e9 flops per factorization); a first-order method (we tried
// spectral projected gradient) needs ~20000 iterations (~2 s) for 6 digits there, as
// the problem is ill-conditioned (an early hold moves every later arrival). On a convex
// piece the result is the optimum of that piece; at a terminal where a bus is early, a
// hold below the gap to the scheduled departure has no effect, and the solver keeps the
// branch it starts in (no hold past the gap) unless the gradient leads out of it.
//
// Size. Memory is O(M L N k) doubles (a few hundred kB for beijing-line-16) and each
// iteration is linear in the number of moves, so scenarios of ~10^5 moves are practical;
// the iterations needed grow with how far effects propagate (loops x stations x buses):
// beijing-line-16 (760 moves) converges in a few thousand iterations, well under a second.
#include "debunch/bounds.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <numeric>

#include "debunch/error.hpp"
#include "debunch/mpc.hpp"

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
  std::vector<double> a, abar, e, dt, slope, ta, te, tdt;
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
    // Previous arrivals per group: station j > 0, first trips at 0, returns at 0 (SPEC 2.4).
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
    a.resize(nodes);
    abar.resize(nodes);
    e.resize(nodes);
    dt.resize(nodes);
    slope.resize(nodes);
    ta.resize(nodes);
    te.resize(nodes);
    tdt.resize(nodes);
    bind.resize(nodes);
  }

  double weight(int m, int kk) const { return std::ldexp(1.0, m < kk ? -m : -(kk - 1)); }  // Eq. 10

  // Forward pass: the total cost at z; records the pieces (dwell slope, terminal binding)
  // and the residuals e, d~ that adjoint() and tangent() linearize around.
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
      const bool terminal = j == 0;
      double dep = a[id] + std::max(0.0, dwell) +
                   (terminal && s.terminal == TerminalRule::Layover ? sch.recovery() : 0.0);
      const double* u = &z[3 * (i * moves + p)];
      dep += u[0];
      bind[id] = terminal && s.terminal == TerminalRule::Schedule && dep < sch.departure(i, p);
      if (bind[id]) dep = sch.departure(i, p);
      a[id + 1] = dep + st.run_time + u[1] + u[2] + tr.delay[x];
      f += al.hold * u[0] * u[0] + al.signal * st.volume_cost * u[1] * u[1] + al.cruise * u[2] * u[2];
    }
    return f;
  }

  // Reverse (adjoint) pass on the current pieces: g = J^T (2 al_1 se + 2 al_2 sd) + 2 W u,
  // J = d arrivals / d forces. With se = e, sd = d~, u = z it is the gradient; with the
  // tangents of a direction v (tangent()) and u = v it is the Hessian-vector product.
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
        g[x + 1] = an + 2.0 * al.signal * s.stations[p % n].volume_cost * u[x + 1];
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

  // Hessian-vector product on the current pieces (exact there: the model is affine).
  void hessian_times(const std::vector<double>& v, std::vector<double>& hv) {
    for (int id : topo) {  // tangent: adot of every arrival along v
      const int i = id / visits, p = id % visits;
      if (p == 0) ta[id] = 0.0;
      const int kk = std::min(k, count[id]);
      te[id] = ta[id];
      tdt[id] = ta[id];
      if (kk > 0)
        for (int m = 1; m <= kk; ++m) tdt[id] -= weight(m, kk) * ta[pred[id * k + m - 1]];
      if (p == moves) continue;
      const int x = 3 * (i * moves + p);
      const double lead = count[id] > 0 ? ta[pred[id * k]] : 0.0;
      const double dep = bind[id] ? 0.0 : ta[id] * (1.0 + slope[id]) - slope[id] * lead + v[x];
      ta[id + 1] = dep + v[x + 1] + v[x + 2];
    }
    adjoint(te, tdt, v, hv);
  }

  // The Hessian's diagonal on the current pieces, the Jacobi preconditioner of CG: u_k
  // and u_c of a move share one column of d arrivals / d u (u_b too unless the terminal
  // rule binds), so one tangent pass per move, from that move's arrival on.
  void hessian_diagonal(std::vector<double>& diag) {
    const Scenario& s = sch.scenario();
    const RewardWeights& al = s.reward;
    std::vector<int> pos(a.size());
    for (size_t q = 0; q < topo.size(); ++q) pos[topo[q]] = static_cast<int>(q);
    for (int i = 0; i < buses; ++i)
      for (int p = 0; p < moves; ++p) {
        const int start = i * visits + p + 1;
        std::fill(ta.begin(), ta.end(), 0.0);
        ta[start] = 1.0;
        double sum = 0.0;
        for (size_t q = pos[start]; q < topo.size(); ++q) {
          const int id = topo[q], pp = id % visits;
          const int kk = std::min(k, count[id]);
          double d = ta[id];
          for (int m = 1; m <= kk; ++m) d -= weight(m, kk) * ta[pred[id * k + m - 1]];
          sum += al.schedule * ta[id] * ta[id] + al.headway * d * d;
          if (pp == moves) continue;
          const double lead = count[id] > 0 ? ta[pred[id * k]] : 0.0;
          ta[id + 1] = bind[id] ? 0.0 : ta[id] * (1.0 + slope[id]) - slope[id] * lead;
        }
        const int x = 3 * (i * moves + p);
        diag[x] = (bind[i * visits + p] ? 0.0 : 2.0 * sum) + 2.0 * al.hold;
        diag[x + 1] = 2.0 * sum + 2.0 * al.signal * s.stations[p % n].volume_cost;
        diag[x + 2] = 2.0 * sum + 2.0 * al.cruise;
      }
  }

  double projected_gradient(const std::vector<double>& z, const std::vector<double>& g) const {
    double pg = 0.0;
    for (size_t x = 0; x < z.size(); ++x) pg = std::max(pg, std::fabs(z[x] - std::clamp(z[x] - g[x], lo[x], hi[x])));
    return pg;
  }
};

}  // namespace

ClairvoyantResult clairvoyant(const Schedule& schedule, const Trace& trace, SimulationOptions options,
                              ClairvoyantOptions solver) {
  const Scenario& sc = schedule.scenario();
  if (trace.buses != sc.buses || trace.moves != schedule.visits_per_bus() - 1)
    throw Error("clairvoyant: the trace does not fit the scenario");
  if (options.downstream < 1) throw Error("downstream buses k must be at least 1");
  Model model(schedule, trace, options);
  const size_t dim = model.lo.size();
  const std::vector<double>& lo = model.lo;
  const std::vector<double>& hi = model.hi;
  std::vector<double> z(dim), g(dim), zt(dim), d(dim), r(dim), q(dim), hq(dim);
  std::vector<char> free_var(dim);
  // Start from the forces `mpc` applies on this trace (a plan without bunching, so the
  // frozen order holds and the dwell kinks are inactive from the first iteration).
  std::vector<Forces> start = solver.start;
  if (start.empty()) {
    ModelPredictive mpc;
    for (const VisitRecord& r : simulate(schedule, trace, mpc, options))
      if (r.has_move) start.push_back(r.u);
  }
  if (start.size() * 3 != dim) throw Error("clairvoyant: the start plan does not fit the scenario");
  for (size_t v = 0; v < start.size(); ++v) {
    const double u[3] = {start[v].hold, start[v].signal, start[v].cruise};
    for (size_t f = 0; f < 3; ++f) z[3 * v + f] = std::clamp(u[f], lo[3 * v + f], hi[3 * v + f]);
  }
  ClairvoyantResult res;
  auto gradient_at = [&](const std::vector<double>& u) {
    const double f = model.forward(u);
    model.adjoint(model.e, model.dt, u, g);
    return f;
  };
  double f = gradient_at(z);
  res.initial_cost = f;
  std::vector<double> precond(dim);
  model.hessian_diagonal(precond);  // at the start; the pieces rarely change after
  for (double& p : precond) p = std::max(p, 1e-12);
  double pg = model.projected_gradient(z, g);
  for (; res.iterations < solver.max_iterations && pg >= solver.tolerance; ++res.iterations) {
    // Bertsekas' epsilon-active set: variables at a bound that the gradient pushes out.
    const double eps = std::min(1e-6, pg);
    double rz = 0.0, rr = 0.0;
    for (size_t x = 0; x < dim; ++x) {
      free_var[x] = lo[x] < hi[x] && !(z[x] <= lo[x] + eps && g[x] > 0.0) &&
                    !(z[x] >= hi[x] - eps && g[x] < 0.0);
      r[x] = free_var[x] ? -g[x] : 0.0;
      q[x] = r[x] / precond[x];
      d[x] = 0.0;
      rz += r[x] * q[x];
      rr += r[x] * r[x];
    }
    // Preconditioned conjugate gradients on the free variables, truncated by the
    // Eisenstat-Walker forcing term.
    const double stop = std::min(0.1, std::sqrt(std::sqrt(rr))) * std::sqrt(rr);
    for (int cg = 0; cg < solver.max_cg && std::sqrt(rr) > stop; ++cg, ++res.hessian_products) {
      model.hessian_times(q, hq);
      double qhq = 0.0;
      for (size_t x = 0; x < dim; ++x) {
        if (!free_var[x]) hq[x] = 0.0;
        qhq += q[x] * hq[x];
      }
      if (qhq <= 1e-14 * rz) break;  // flat direction (zero control weights)
      const double step = rz / qhq;
      double rz_new = 0.0;
      rr = 0.0;
      for (size_t x = 0; x < dim; ++x) {
        d[x] += step * q[x];
        r[x] -= step * hq[x];
        rz_new += r[x] * r[x] / precond[x];
        rr += r[x] * r[x];
      }
      for (size_t x = 0; x < dim; ++x) q[x] = r[x] / precond[x] + (rz_new / rz) * q[x];
      rz = rz_new;
    }
    // Armijo along the projection arc; if the Newton arc fails, the gradient arc.
    bool accepted = false;
    double ft = f;
    for (int attempt = 0; attempt < 2 && !accepted; ++attempt) {
      if (attempt == 1)
        for (size_t x = 0; x < dim; ++x) d[x] = -g[x] / precond[x];
      double step = 1.0;
      for (int ls = 0; ls < 50 && !accepted; ++ls, step *= 0.5) {
        double decrease = 0.0;
        for (size_t x = 0; x < dim; ++x) {
          zt[x] = std::clamp(z[x] + step * d[x], lo[x], hi[x]);
          decrease += g[x] * (zt[x] - z[x]);
        }
        if (decrease >= 0.0) continue;
        ft = model.forward(zt);
        accepted = ft <= f + 1e-4 * decrease;
      }
    }
    if (!accepted) break;  // no descent left at this precision
    z.swap(zt);
    const double before = f;
    f = gradient_at(z);
    pg = model.projected_gradient(z, g);
    if (before - f <= 1e-15 * std::fabs(f)) break;  // stalled at rounding level
  }
  res.model_cost = f;
  res.projected_gradient = pg;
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
  return clairvoyant(schedule, trace, options).cost;
}

}  // namespace debunch
