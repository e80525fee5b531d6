// The paper's stability conditions (docs/model.md section 7) as pure functions of a GainSet and Q.
//
// Nothing here simulates. Given the observer gains r, the observer error matrix A(r) is formed,
// the Lyapunov equation A^T P + P A = -Q (14) is solved for P, and the margins H, ab_i, bb_i are
// evaluated exactly as docs/model.md section 7 prints them. A margin > 0 means that condition
// holds.
//
// docs/model.md section 7 also proves that, for this A, every ab_i > 0 forces
// H < b_02/n - 4 (n-1) b_02 < 0, so the printed conditions cannot all hold at once. The report
// carries that bound so that callers (the CLI, a tuner) can say so plainly instead of searching.
//
// Indices: the page counts blocks from 1, GainSet vectors and the report's vectors from 0
// (ab[0] is ab_1). Margin names ("ab1", "bb3") use the page's 1-based numbering.
#pragma once

#include <Eigen/Dense>
#include <complex>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sim/model/gains.h"

namespace fotune::tuning {

// The observer error matrix A of (13): first column -r, ones on the superdiagonal, zeros elsewhere.
// Its characteristic polynomial is s^n + r_1 s^(n-1) + ... + r_(n-1) s + r_n.
// Throws std::invalid_argument if r is empty.
Eigen::MatrixXd ObserverMatrix(const std::vector<double>& r);

// Whether s^n + r_1 s^(n-1) + ... + r_n (the characteristic polynomial of ObserverMatrix(r)) has
// every root in the open left half-plane, by the Routh-Hurwitz test on these exact coefficients
// (strict: a root on the imaginary axis is not Hurwitz). Deciding from the coefficients avoids the
// rounding of an eigenvalue computation at the boundary; for n = 3 it is exactly
// r_1 > 0 && r_3 > 0 && r_1 r_2 > r_3 in floating point. False for empty or non-finite r.
bool IsHurwitzPolynomial(const std::vector<double>& r);

// Solves the continuous Lyapunov equation A^T P + P A = -Q for P by the Kronecker system
// (I (x) A^T + A^T (x) I) vec(P) = -vec(Q) with full-pivot LU and two steps of iterative
// refinement; meant for n up to about 10 (the system is n^2 x n^2). When Q is symmetric the result
// is symmetrised (the exact solution then is). The solution is unique iff no two eigenvalues of A
// sum to zero, which holds when A is Hurwitz.
// Throws std::invalid_argument if A is not square, Q has another size, or the system is singular.
Eigen::MatrixXd SolveLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q);

// Every quantity of docs/model.md section 7 for one gain set and one Q.
// When A is not Hurwitz, P does not certify anything: P, lyapunov_residual, norm_P, H0, H1, H and
// every bb_i are NaN (ToJson writes null, FormatReport "n/a"); eig_A, lambda_min_Q, ab and
// H_upper_bound do not depend on P and are always set.
struct ConditionReport {
  int n = 0;                                // plant order
  bool hurwitz = false;                     // A(r) Hurwitz (IsHurwitzPolynomial)
  std::vector<std::complex<double>> eig_A;  // eigenvalues of A, largest real part first
  Eigen::MatrixXd P;                        // solution of A^T P + P A = -Q
  double lyapunov_residual = 0.0;           // ||A^T P + P A + Q||_F / ||Q||_F
  double norm_P = 0.0;                      // spectral norm ||P||
  double lambda_min_Q = 0.0;                // smallest eigenvalue of Q
  double H0 = 0.0;                          // lambda_min(Q) - 2n/b_01 - n ||P||^2 / b_02
  double H1 = 0.0;                          // H0 minus the a-terms of (40)
  double H = 0.0;                           // H1 - 2 b_02 sum a_i^2; condition H > 0
  std::vector<double> ab;                   // ab_1..ab_n; conditions ab_i > 0
  std::vector<double> bb;                   // bb_1..bb_n; conditions bb_i > 0
  // b_02/n - 4 (n-1) b_02 (< 0 for every n >= 2). A strict upper bound on H whenever every ab_i > 0
  // (ab_i > 0 for i < n is what the proof uses); always set, whether it applies or not.
  double H_upper_bound = 0.0;
  bool all_hold = false;  // hurwitz && H > 0 && every ab_i > 0 && every bb_i > 0

  // True when every ab_i > 0, that is when H_upper_bound bounds H and so H > 0 is impossible.
  bool BoundApplies() const;

  // The margins by name in a fixed order: "H", "ab1".."abn", "bb1".."bbn". A value > 0 means the
  // condition holds; NaN (H and bb when A is not Hurwitz) means it cannot be evaluated and fails.
  std::vector<std::pair<std::string, double>> Margins() const;
};

// Evaluates every condition of docs/model.md section 7 for gains of order n = gains.order().
// Throws std::invalid_argument if model::Validate finds a problem with the gains (gains.Q is
// ignored) or if Q is not n x n, finite, symmetric and positive definite.
ConditionReport CheckConditions(const model::GainSet& gains, const Eigen::MatrixXd& Q);

// The same with Q = gains.Q, or the identity when gains.Q is empty.
ConditionReport CheckConditions(const model::GainSet& gains);

// Parses the CLI's --Q value for order n:
//   "identity"           the n x n identity;
//   "diag:q1,q2,...,qn"  a diagonal matrix, exactly n finite entries, each > 0;
//   anything else        a path to a JSON file {"Q": [[...], ...]}: n rows of n finite numbers,
//                        symmetric (to 1e-12 relative, then symmetrised) and positive definite.
// Throws std::invalid_argument naming the offending entry, for example
// "--Q diag: entry 2 ('x') is not a number" (entries counted from 1, like q1..qn) or
// "Q.json: Q[1][2]: must be a number" (JSON paths counted from 0).
Eigen::MatrixXd ParseQ(const std::string& spec, int n);

// The report as JSON with exactly the keys norm_P, lambda_min_Q, hurwitz, eig_A (array of [re,
// im]), lyapunov_residual, H0, H1, H, ab, bb, H_upper_bound, all_hold. NaN values are written as
// null.
nlohmann::json ToJson(const ConditionReport& report);

// A human-readable table: eigenvalues of A, the Lyapunov residual, ||P||, lambda_min(Q), H0, H1,
// then H, ab_i, bb_i each with pass/FAIL, the H bound, and a plain sentence on feasibility: the
// printed conditions cannot all hold together (docs/model.md section 7). Ends with a newline.
std::string FormatReport(const ConditionReport& report);

}  // namespace fotune::tuning
