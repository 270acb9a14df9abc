#!/usr/bin/python3
"""Correlated delays (docs/model.md 2.3) worked out a second way, for
tests/model/correlated_delays_test.cpp (CorrelatedDelays.ShortChainsMatchAnIndependentScript).

Standard library only. The counter (SplitMix64) is integer arithmetic; Phi is math.erfc
and Phi^-1 statistics.NormalDist (not the C++ code's Cody erfc and hand-written exp/log),
so agreement to ~1e-9 s checks the chain, its order and the quantile maps, not one
implementation against itself.

Scenario: Beijing line 16's 20 segments (tests/support/test_scenarios.hpp, beijing(3, 2)):
M = 3 buses, L = 2 loops, volume cost 1 everywhere (rho = 0.01). Segment j = 5, so the
chain's links k = 0..5 are the moves p = loop*20 + 5 of buses 0, 1, 2 per loop.

Run:  /usr/bin/python3 tests/model/correlated_delays_golden.py
"""
import math
from statistics import NormalDist

MASK = (1 << 64) - 1
N01 = NormalDist()


def mix64(x):
    x = (x + 0x9E3779B97F4A7C15) & MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & MASK
    return x ^ (x >> 31)


def counter_bits(seed, stream, bus, visit, index=0):
    h = mix64(seed)
    h = mix64(h ^ ((stream << 32) | index))
    h = mix64(h ^ ((bus << 32) | visit))
    return h


def unit_open(bits):
    return ((bits >> 12) + 0.5) / 2.0**52


def phi(x):
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def truncated_normal(mu, sigma, lo, hi, u):
    a, b = (lo - mu) / sigma, (hi - mu) / sigma
    mirror = a > 0
    if mirror:
        a, b = -b, -a
    fa, fb = phi(a), phi(b)
    z = N01.inv_cdf(fa + u * (fb - fa))
    z = min(max(z, a), b)
    return mu + sigma * (-z if mirror else z)


def chain(seed, segment, buses, loops, stations, rho_phi):
    """Phi(z_k) for k = loop*M + bus, and the U_k it came from."""
    us, out = [], []
    z = 0.0
    s = math.sqrt(1.0 - rho_phi * rho_phi)
    for loop in range(loops):
        for bus in range(buses):
            u = unit_open(counter_bits(seed, 1, bus, loop * stations + segment))  # stream Delay = 1
            eps = N01.inv_cdf(u)
            z = eps if not out else rho_phi * z + s * eps
            us.append(u)
            out.append(phi(z))
    return us, out


def show(name, values):
    print(f"// {name}")
    print("{" + ", ".join(f"{v:.17g}" for v in values) + "}")


M, L, N, J = 3, 2, 20, 5
MU = 0.0 + 10.0 * 0.01  # mu_j = mu_0 + kappa rho_j

# 1. Truncated normal, defaults (sigma 10, [-5, 30]), phi = 0.6, seed 7.
us, v = chain(7, J, M, L, N, 0.6)
show("U_k, seed 7, segment 5", us)
show("truncated normal, phi 0.6, seed 7, segment 5", [truncated_normal(MU, 10.0, -5.0, 30.0, x) for x in v])
# 2. The mirrored case: mean -20 (mu_j = -19.9 < min), phi 0.9, seed 11.
_, v = chain(11, J, M, L, N, 0.9)
show("truncated normal mean -20 (mirrored), phi 0.9, seed 11, segment 5",
     [truncated_normal(-20.0 + 10.0 * 0.01, 10.0, -5.0, 30.0, x) for x in v])
# 3. Uniform on [-5, 30], phi 0.3, seed 7.
_, v = chain(7, J, M, L, N, 0.3)
show("uniform [-5, 30], phi 0.3, seed 7, segment 5", [-5.0 + (30.0 - -5.0) * x for x in v])
# 4. Empirical: segment 5 observed {-2, 0, 1, 4, 9}, phi 0.6, seed 7: index floor(u n).
obs = [-2.0, 0.0, 1.0, 4.0, 9.0]
_, v = chain(7, J, M, L, N, 0.6)
show("empirical {-2, 0, 1, 4, 9}, phi 0.6, seed 7, segment 5",
     [obs[min(int(x * len(obs)), len(obs) - 1)] for x in v])
