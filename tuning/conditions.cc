#include "tuning/conditions.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "sim/io/json_reader.h"
#include "util/validation.h"

namespace fotune::tuning {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Empty when Q is n x n, finite, symmetric (the tolerance of model::Validate) and positive
// definite; otherwise one message starting with `where`.
std::string CheckQ(const Eigen::MatrixXd& Q, int n, const std::string& where) {
  if (Q.rows() != n || Q.cols() != n) {
    return fmt::format("{}: is {}x{}, must be {}x{}", where, Q.rows(), Q.cols(), n, n);
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      if (!std::isfinite(Q(i, j))) return fmt::format("{}[{}][{}]: must be finite", where, i, j);
    }
  }
  int wi = 0, wj = 0;
  double asym = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (std::abs(Q(i, j) - Q(j, i)) > asym) asym = std::abs(Q(i, j) - Q(j, i)), wi = i, wj = j;
    }
  }
  if (asym > 1e-12 * (1.0 + Q.norm())) {
    return fmt::format("{}: must be symmetric ({}[{}][{}] = {} but {}[{}][{}] = {})", where, where,
                       wi, wj, Q(wi, wj), where, wj, wi, Q(wj, wi));
  }
  const Eigen::MatrixXd Qs = 0.5 * (Q + Q.transpose());
  const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Qs).eigenvalues().minCoeff();
  if (!(lmin > 0.0)) {
    return fmt::format("{}: must be positive definite (smallest eigenvalue {:.6g})", where, lmin);
  }
  return {};
}

std::string_view Trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t");
  return s.substr(first, last - first + 1);
}

// Parses the whole of `s` as a double (an optional leading '+' allowed); false otherwise.
bool ParseDouble(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

Eigen::MatrixXd ParseDiag(std::string_view list, int n) {
  std::vector<std::string_view> entries;
  for (size_t start = 0;;) {
    const size_t comma = list.find(',', start);
    entries.push_back(list.substr(start, comma == std::string_view::npos ? comma : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (static_cast<int>(entries.size()) != n) {
    throw std::invalid_argument(
        fmt::format("--Q diag: has {} entries, must have n = {}", entries.size(), n));
  }
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    const std::string_view text = Trim(entries[static_cast<size_t>(i)]);
    double v = 0.0;
    if (!ParseDouble(text, v)) {
      throw std::invalid_argument(
          fmt::format("--Q diag: entry {} ('{}') is not a number", i + 1, text));
    }
    if (!std::isfinite(v) || !(v > 0.0)) {
      throw std::invalid_argument(
          fmt::format("--Q diag: entry {} ({}) must be finite and > 0", i + 1, text));
    }
    Q(i, i) = v;
  }
  return Q;
}

Eigen::MatrixXd ParseQFile(const std::string& path, int n) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    throw std::invalid_argument(
        fmt::format("--Q '{}': not 'identity' or 'diag:q1,...,qn', and no such file", path));
  }
  // The checks of every input file: a directory, size, NUL bytes, nesting, duplicate keys.
  nlohmann::json doc;
  try {
    doc = io::ReadJsonFile(path, "--Q file");
  } catch (const std::invalid_argument& e) {  // "--Q file 'PATH': why" -> "PATH: why"
    const std::string message = e.what(), prefix = "--Q file '" + path + "': ";
    throw std::invalid_argument(
        message.starts_with(prefix) ? path + ": " + message.substr(prefix.size()) : message);
  }
  if (!doc.is_object() || !doc.contains("Q")) {
    throw std::invalid_argument(fmt::format("{}: must be an object with key \"Q\"", path));
  }
  const nlohmann::json& rows = doc["Q"];
  if (!rows.is_array()) {
    throw std::invalid_argument(fmt::format("{}: Q: must be an array of n = {} rows", path, n));
  }
  if (static_cast<int>(rows.size()) != n) {
    throw std::invalid_argument(
        fmt::format("{}: Q: has {} rows, must have n = {}", path, rows.size(), n));
  }
  Eigen::MatrixXd Q(n, n);
  for (int i = 0; i < n; ++i) {
    const nlohmann::json& row = rows[static_cast<size_t>(i)];
    if (!row.is_array()) {
      throw std::invalid_argument(
          fmt::format("{}: Q[{}]: must be an array of n = {} numbers", path, i, n));
    }
    if (static_cast<int>(row.size()) != n) {
      throw std::invalid_argument(
          fmt::format("{}: Q[{}]: has {} entries, must have n = {}", path, i, row.size(), n));
    }
    for (int j = 0; j < n; ++j) {
      const nlohmann::json& v = row[static_cast<size_t>(j)];
      if (!v.is_number()) {
        throw std::invalid_argument(fmt::format("{}: Q[{}][{}]: must be a number", path, i, j));
      }
      Q(i, j) = v.get<double>();
    }
  }
  if (std::string msg = CheckQ(Q, n, "Q"); !msg.empty()) {
    throw std::invalid_argument(fmt::format("{}: {}", path, msg));
  }
  return 0.5 * (Q + Q.transpose());
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

std::string Fmt(double v) { return std::isnan(v) ? std::string("n/a") : fmt::format("{:.6g}", v); }

const char* Verdict(double margin) { return margin > 0.0 ? "pass" : "FAIL"; }

}  // namespace

// docs/model.md (13): first column -r, ones above the diagonal.
Eigen::MatrixXd ObserverMatrix(const std::vector<double>& r) {
  if (r.empty()) throw std::invalid_argument("ObserverMatrix: r must not be empty");
  const int n = static_cast<int>(r.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    A(i, 0) = -r[static_cast<size_t>(i)];  // (13)
    if (i + 1 < n) A(i, i + 1) = 1.0;
  }
  return A;
}

bool IsHurwitzPolynomial(const std::vector<double>& r) {
  if (r.empty()) return false;
  for (double v : r) {
    if (!std::isfinite(v)) return false;
  }
  // docs/model.md 7, A Hurwitz. Routh array of s^n + r_1 s^(n-1) + ... + r_n: rows n+1, the first
  // two from the coefficients.
  const size_t n = r.size();
  const size_t width = n / 2 + 1;
  auto coeff = [&](size_t k) { return k == 0 ? 1.0 : (k <= n ? r[k - 1] : 0.0); };
  std::vector<double> prev(width), cur(width), next(width);
  for (size_t j = 0; j < width; ++j) {
    prev[j] = coeff(2 * j);
    cur[j] = coeff(2 * j + 1);
  }
  for (size_t row = 1; row <= n; ++row) {
    if (!(cur[0] > 0.0)) return false;
    if (row == n) break;
    for (size_t j = 0; j < width; ++j) {
      const double a = j + 1 < width ? prev[j + 1] : 0.0;
      const double b = j + 1 < width ? cur[j + 1] : 0.0;
      next[j] = (cur[0] * a - prev[0] * b) / cur[0];
    }
    std::swap(prev, cur);
    std::swap(cur, next);
  }
  return true;
}

Eigen::MatrixXd SolveLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q) {
  const Eigen::Index n = A.rows();
  if (A.cols() != n || n == 0) {
    throw std::invalid_argument(
        fmt::format("SolveLyapunov: A is {}x{}, must be square and non-empty", A.rows(), A.cols()));
  }
  if (Q.rows() != n || Q.cols() != n) {
    throw std::invalid_argument(
        fmt::format("SolveLyapunov: Q is {}x{}, must be {}x{}", Q.rows(), Q.cols(), n, n));
  }
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd At = A.transpose();
  // Column-major vec: vec(A^T P) = (I (x) A^T) vec(P), vec(P A) = (A^T (x) I) vec(P).
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n * n, n * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      K.block(i * n, j * n, n, n) += I(i, j) * At + At(i, j) * I;
    }
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
  if (!lu.isInvertible()) {
    throw std::invalid_argument(
        "SolveLyapunov: A^T P + P A = -Q has no unique solution (two eigenvalues of A sum to 0)");
  }
  const Eigen::VectorXd rhs = -Eigen::Map<const Eigen::VectorXd>(Q.data(), n * n);
  Eigen::VectorXd p = lu.solve(rhs);  // (14)
  for (int step = 0; step < 2; ++step) p += lu.solve(rhs - K * p);
  Eigen::MatrixXd P = Eigen::Map<const Eigen::MatrixXd>(p.data(), n, n);
  if (Q == Q.transpose()) P = 0.5 * (P + P.transpose()).eval();
  return P;
}

bool ConditionReport::BoundApplies() const {
  return !ab.empty() && std::all_of(ab.begin(), ab.end(), [](double v) { return v > 0.0; });
}

std::vector<std::pair<std::string, double>> ConditionReport::Margins() const {
  std::vector<std::pair<std::string, double>> out;
  out.reserve(1 + ab.size() + bb.size());
  out.emplace_back("H", H);
  for (size_t i = 0; i < ab.size(); ++i) out.emplace_back(fmt::format("ab{}", i + 1), ab[i]);
  for (size_t i = 0; i < bb.size(); ++i) out.emplace_back(fmt::format("bb{}", i + 1), bb[i]);
  return out;
}

ConditionReport CheckConditions(const model::GainSet& gains, const Eigen::MatrixXd& Q) {
  const int n = gains.order();
  model::GainSet copy = gains;
  copy.Q.resize(0, 0);  // the Q in use is the argument
  util::ThrowIfProblems(model::Validate(copy, n), "CheckConditions");
  if (std::string msg = CheckQ(Q, n, "Q"); !msg.empty()) {
    throw std::invalid_argument("CheckConditions: " + msg);
  }
  const auto at = [](const std::vector<double>& v, int i) { return v[static_cast<size_t>(i)]; };
  const Eigen::MatrixXd Qs = 0.5 * (Q + Q.transpose());

  ConditionReport rep;
  rep.n = n;
  const Eigen::MatrixXd A = ObserverMatrix(gains.r);
  const Eigen::VectorXcd eig = Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues();
  rep.eig_A.assign(eig.data(), eig.data() + eig.size());
  std::sort(rep.eig_A.begin(), rep.eig_A.end(),
            [](const std::complex<double>& x, const std::complex<double>& y) {
              return x.real() != y.real() ? x.real() > y.real() : x.imag() > y.imag();
            });
  rep.hurwitz = IsHurwitzPolynomial(gains.r);
  rep.lambda_min_Q = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Qs).eigenvalues().minCoeff();

  // docs/model.md 7: ab_1, ab_k (1 < k < n), ab_n as in the printed list of conditions.
  const double b02 = gains.b02;
  rep.ab.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double b1 = at(gains.b1, i), b2 = at(gains.b2, i), b3 = at(gains.b3, i);
    double loss;
    if (i == 0) {
      loss = 1.0 / (2.0 * b1) + b2 + b3 + 1.0 / (2.0 * gains.b15);  // (34)/(37)
    } else if (i < n - 1) {
      loss = 1.0 / (2.0 * b1) + b2 + b3;  // (37)
    } else {
      loss = 1.0 / (2.0 * b1) + b2 / 2.0 + b3;  // (38)
    }
    rep.ab[static_cast<size_t>(i)] = at(gains.a, i) - loss - 2.0 * b02;  // (41)
  }
  // docs/model.md 7 ("cannot all hold at once"): H < b_02/n - 4 (n-1) b_02 once every ab_i > 0.
  rep.H_upper_bound = b02 / n - 4.0 * (n - 1) * b02;

  rep.P = Eigen::MatrixXd::Constant(n, n, kNaN);
  rep.lyapunov_residual = rep.norm_P = rep.H0 = rep.H1 = rep.H = kNaN;
  rep.bb.assign(static_cast<size_t>(n), kNaN);
  if (rep.hurwitz) {
    try {
      rep.P = SolveLyapunov(A, Qs);  // docs/model.md (14): A^T P + P A = -Q
    } catch (const std::invalid_argument&) {
      // Numerically singular at the edge of the Hurwitz region: P stays NaN.
    }
  }
  if (rep.P.allFinite()) {
    const Eigen::MatrixXd& P = rep.P;
    rep.lyapunov_residual = (A.transpose() * P + P * A + Qs).norm() / Qs.norm();
    rep.norm_P =
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(P).eigenvalues().cwiseAbs().maxCoeff();
    const double p2 = rep.norm_P * rep.norm_P;
    // docs/model.md 7: H0, H1 (the a-terms of (40)), H.
    rep.H0 = rep.lambda_min_Q - 2.0 * n / gains.b01 - n * p2 / b02;  // (17)/(18)/(19)
    double h1 = rep.H0 - (1.0 + at(gains.a, 0)) / (2.0 * gains.b16);
    double sum_a2 = 0.0;
    for (int j = 0; j < n; ++j) {
      const double a = at(gains.a, j), a2 = a * a;
      h1 -= (j < n - 1 ? a2 + a2 * a2 : a2 * a2) / (2.0 * at(gains.b2, j));  // (40)
      sum_a2 += a2;
    }
    rep.H1 = h1;
    rep.H = h1 - 2.0 * b02 * sum_a2;    // (41)
    for (int i = 0; i < n; ++i) {       // docs/model.md 7: bb_i
      rep.bb[static_cast<size_t>(i)] =  // (40)/(42)
          at(gains.etab, i) / (2.0 * at(gains.eta, i)) -
          (gains.b01 * p2 + 1.0 / (2.0 * at(gains.b3, i)) + 1.0 / (2.0 * at(gains.b4, i)));
    }
  }
  // docs/model.md 7: all conditions hold.
  const auto pos = [](double v) { return v > 0.0; };
  rep.all_hold = rep.hurwitz && rep.H > 0.0 && std::all_of(rep.ab.begin(), rep.ab.end(), pos) &&
                 std::all_of(rep.bb.begin(), rep.bb.end(), pos);
  return rep;
}

ConditionReport CheckConditions(const model::GainSet& gains) {
  if (gains.Q.size() != 0) return CheckConditions(gains, gains.Q);
  const int n = std::max(gains.order(), 0);
  return CheckConditions(gains, Eigen::MatrixXd::Identity(n, n));  // docs/model.md 7: Q = I
}

Eigen::MatrixXd ParseQ(const std::string& spec, int n) {
  if (n < 1) throw std::invalid_argument(fmt::format("--Q: order n = {} must be >= 1", n));
  if (spec == "identity") return Eigen::MatrixXd::Identity(n, n);
  constexpr std::string_view kDiag = "diag:";
  if (spec.starts_with(kDiag)) return ParseDiag(std::string_view(spec).substr(kDiag.size()), n);
  if (spec.empty()) {
    throw std::invalid_argument("--Q: empty; use 'identity', 'diag:q1,...,qn' or a JSON file");
  }
  return ParseQFile(spec, n);
}

nlohmann::json ToJson(const ConditionReport& rep) {
  nlohmann::json eig = nlohmann::json::array();
  for (const auto& z : rep.eig_A) eig.push_back({Num(z.real()), Num(z.imag())});
  nlohmann::json ab = nlohmann::json::array(), bb = nlohmann::json::array();
  for (double v : rep.ab) ab.push_back(Num(v));
  for (double v : rep.bb) bb.push_back(Num(v));
  return {{"norm_P", Num(rep.norm_P)},
          {"lambda_min_Q", Num(rep.lambda_min_Q)},
          {"hurwitz", rep.hurwitz},
          {"eig_A", eig},
          {"lyapunov_residual", Num(rep.lyapunov_residual)},
          {"H0", Num(rep.H0)},
          {"H1", Num(rep.H1)},
          {"H", Num(rep.H)},
          {"ab", ab},
          {"bb", bb},
          {"H_upper_bound", Num(rep.H_upper_bound)},
          {"all_hold", rep.all_hold}};
}

std::string FormatReport(const ConditionReport& rep) {
  std::string out = fmt::format("Stability conditions (docs/model.md section 7), n = {}\n", rep.n);
  out += "  eigenvalues of A:";
  for (const auto& z : rep.eig_A) {
    out += z.imag() == 0.0 ? fmt::format("  {:.6g}", z.real())
                           : fmt::format("  {:.6g}{:+.6g}i", z.real(), z.imag());
  }
  out += fmt::format("\n  A Hurwitz: {}\n", rep.hurwitz ? "yes" : "NO");
  if (!rep.hurwitz) {
    out +=
        "  A is not Hurwitz, so A^T P + P A = -Q gives no valid P: ||P||, H0, H1, H and bb_i\n"
        "  are undefined (n/a) and count as failed.\n";
  } else if (std::isnan(rep.norm_P)) {
    out +=
        "  A is at the edge of the Hurwitz region: the Lyapunov equation is numerically\n"
        "  singular, so ||P||, H0, H1, H and bb_i are undefined (n/a) and count as failed.\n";
  }
  out +=
      fmt::format("  Lyapunov residual ||A^T P + P A + Q||_F / ||Q||_F = {}\n",
                  std::isnan(rep.lyapunov_residual) ? std::string("n/a")
                                                    : fmt::format("{:.3g}", rep.lyapunov_residual));
  out += fmt::format("  ||P|| = {}   lambda_min(Q) = {}\n", Fmt(rep.norm_P), Fmt(rep.lambda_min_Q));
  out += fmt::format("  H0 = {}   H1 = {}\n", Fmt(rep.H0), Fmt(rep.H1));
  out += fmt::format("  {:<10} {:>14}  {}\n", "condition", "margin", "verdict");
  for (const auto& [name, value] : rep.Margins()) {
    out += fmt::format("  {:<10} {:>14}  {}\n", name + " > 0", Fmt(value), Verdict(value));
  }
  out += fmt::format("  H bound b02/n - 4(n-1) b02 = {}\n", Fmt(rep.H_upper_bound));
  if (rep.BoundApplies()) {
    out += fmt::format(
        "  Every ab_i > 0, so H < {} < 0 for any r and Q: the printed conditions cannot all hold\n"
        "  at once (docs/model.md section 7). They are sufficient, not necessary: the loop may "
        "still "
        "track.\n",
        Fmt(rep.H_upper_bound));
  } else {
    out +=
        "  Some ab_i <= 0, so the conditions fail already; and no gain set satisfies every\n"
        "  ab_i > 0 together with H > 0 (docs/model.md section 7): they cannot all hold at once.\n";
  }
  out += fmt::format("  All conditions hold: {}\n", rep.all_hold ? "yes" : "no");
  return out;
}

}  // namespace fotune::tuning
