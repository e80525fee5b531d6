// The scenario bound of sampling-and-discarding (Campi and Garatti, "A sampling-and-discarding
// approach to chance-constrained optimization: feasibility and optimality", JOTA 148, 2011):
// a decision with d decision variables chosen from N independent scenarios and violating k of
// them has a violation probability above eps with probability at most
//
//   B(N, d, k, eps) = C(k + d - 1, k) * sum_{i=0}^{k+d-1} C(N, i) eps^i (1 - eps)^(N - i)
//
// (k = 0 is the 2008 bound of "The exact feasibility of randomized solutions of uncertain convex
// programs": sum_{i=0}^{d-1}, d terms). It holds for convex programs; a non-convex design reads it
// as a guide only. Every sum is of log terms (lgamma) added in log space around the largest term,
// so N up to 1e6 is stable. Pure functions, safe from any thread.
#pragma once

namespace fotune::tuning {

// ln P(X <= m) of X ~ Binomial(n, p), 0 <= m, n >= 0, 0 <= p <= 1 (no argument checks).
double LogBinomialCdf(long n, long m, double p);

// ln B(N, d, k, eps) above (no argument checks).
double LogScenarioTail(long scenarios, int coordinates, long violated, double epsilon);

// The smallest N with B(N, d, k, epsilon) <= beta. Throws std::invalid_argument naming the
// argument: epsilon or beta outside (0, 1), d < 1, k < 0, or no N up to 1e9.
long ScenarioCount(double epsilon, double beta, int coordinates, long violated = 0);

// The epsilon with B(N, d, k, epsilon) = beta (bisection on the decreasing tail, to 1e-15): with
// confidence 1 - beta the violation probability is at most this. Throws std::invalid_argument
// naming the argument: N <= 0, d < 1, k < 0, k + d > N, beta outside (0, 1).
double ScenarioEpsilon(long scenarios, int coordinates, long violated, double beta);

}  // namespace fotune::tuning
