// fotune.Problem: one tuning problem (case, gains, space, objective, constraints: fotune.tune's
// arguments, parsed by MakeTuningProblem) that evaluates points for an optimiser written in
// Python. evaluate is TuningProblem::Evaluate (what a tune run's start evaluation is);
// evaluate_many evaluates the rows of a matrix with the GIL released, in packs of
// kPointBatchLanes through TuningProblem::EvaluateMany (tuning::EvaluatePacked, as NSGA-II) or,
// with batch=False, row by row through Evaluate, the rows or packs in parallel on `threads`.
// Points are checked before anything runs: the length, finite entries, inside the bounds.
#include <fmt/format.h>
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <mutex>

#include "python/bindings.h"
#include "tuning/nsga2.h"
#include "util/validation.h"

namespace fotune::python {

namespace {

using Matrix = py::array_t<double, py::array::c_style | py::array::forcecast>;

class Problem {
 public:
  Problem(tuning::TuningProblem problem, int threads)
      : problem_(std::move(problem)),
        threads_(threads),
        lower_(problem_.LowerBounds()),
        upper_(problem_.UpperBounds()) {}

  int dimension() const { return problem_.dimension(); }
  const tuning::TuningProblem& problem() const { return problem_; }
  const std::vector<double>& lower() const { return lower_; }
  const std::vector<double>& upper() const { return upper_; }

  // Entry k of a point named `name` ("x[2]", "X[3, 2]"): finite and inside the bounds unless
  // `any_finite`.
  void CheckEntry(double v, int k, const std::string& name, bool any_finite) const {
    if (!std::isfinite(v)) {
      throw std::invalid_argument(fmt::format("{}: must be finite, got {}", name, v));
    }
    if (!any_finite && (v < lower_[k] || v > upper_[k])) {
      throw std::invalid_argument(fmt::format("{} ({}): must be in [{}, {}] (p.bounds), got {}",
                                              name, problem_.space().coordinates()[k].label,
                                              lower_[k], upper_[k], v));
    }
  }

  std::vector<double> Point(const py::object& value, bool any_finite) const {
    const Matrix a = Array(value, "x");
    if (a.ndim() != 1 || a.shape(0) != dimension()) {
      throw std::invalid_argument(
          fmt::format("x: must be a 1-D array of {} entries (p.dimension), got shape {}",
                      dimension(), Shape(a)));
    }
    std::vector<double> x(a.data(), a.data() + dimension());
    for (int k = 0; k < dimension(); ++k) CheckEntry(x[k], k, fmt::format("x[{}]", k), any_finite);
    return x;
  }

  std::vector<std::vector<double>> Points(const py::object& value) const {
    const Matrix a = Array(value, "X");
    if (a.ndim() != 2 || a.shape(1) != dimension()) {
      throw std::invalid_argument(
          fmt::format("X: must be a 2-D array of shape (N, {}) (a row per point), got shape {}",
                      dimension(), Shape(a)));
    }
    std::vector<std::vector<double>> points(static_cast<size_t>(a.shape(0)));
    for (size_t r = 0; r < points.size(); ++r) {
      const double* row = a.data() + r * static_cast<size_t>(dimension());
      points[r].assign(row, row + dimension());
      for (int k = 0; k < dimension(); ++k) {
        CheckEntry(points[r][k], k, fmt::format("X[{}, {}]", r, k), false);
      }
    }
    return points;
  }

  tuning::Evaluation Evaluate(const std::vector<double>& x) {
    const std::unique_lock<std::mutex> lock = Lock();
    return RunReleased([&](const util::CancelFlag& cancel) {
      problem_.set_cancel(&cancel);
      return InArena([&] { return problem_.Evaluate(x, workspace_); });
    });
  }

  std::vector<tuning::Evaluation> EvaluateMany(const std::vector<std::vector<double>>& points,
                                               bool batch) {
    const std::unique_lock<std::mutex> lock = Lock();
    return RunReleased([&](const util::CancelFlag& cancel) {
      problem_.set_cancel(&cancel);
      return InArena([&] {
        if (batch) return tuning::EvaluatePacked(problem_, points);
        std::vector<tuning::Evaluation> out(points.size());
        oneapi::tbb::enumerable_thread_specific<tuning::TuningProblem::Workspace> workspaces;
        oneapi::tbb::parallel_for(oneapi::tbb::blocked_range<size_t>(0, points.size(), 1),
                                  [&](const oneapi::tbb::blocked_range<size_t>& range) {
                                    auto& ws = workspaces.local();
                                    for (size_t k = range.begin(); k != range.end(); ++k) {
                                      out[k] = problem_.Evaluate(points[k], ws);
                                    }
                                  });
        return out;
      });
    });
  }

 private:
  // mutex_, waited for with the GIL released (a call holding it takes the GIL back now and then).
  std::unique_lock<std::mutex> Lock() {
    std::unique_lock<std::mutex> lock(mutex_, std::defer_lock);
    const py::gil_scoped_release release;
    lock.lock();
    return lock;
  }
  static Matrix Array(const py::object& value, const std::string& name) {
    try {
      return value.cast<Matrix>();
    } catch (const py::cast_error&) {
      throw std::invalid_argument(fmt::format("{}: must be an array of numbers", name));
    } catch (const py::error_already_set&) {  // numpy's conversion refused it
      throw std::invalid_argument(fmt::format("{}: must be an array of numbers", name));
    }
  }
  static std::string Shape(const Matrix& a) {
    std::string s = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) {
      s += (d ? ", " : "") + std::to_string(a.shape(d));
    }
    return s + (a.ndim() == 1 ? ",)" : ")");
  }
  // work() in an arena of threads_ threads (0: TBB's default, every core).
  template <class Work>
  auto InArena(Work&& work) -> decltype(work()) {
    if (threads_ == 0) return work();
    oneapi::tbb::task_arena arena(threads_);
    return arena.execute(work);
  }

  tuning::TuningProblem problem_;
  int threads_ = 0;
  std::vector<double> lower_, upper_;
  tuning::TuningProblem::Workspace workspace_;  // evaluate's
  std::mutex mutex_;                            // one call at a time (workspace_, set_cancel)
};

py::array_t<double> NumpyVector(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

}  // namespace

void RegisterProblem(py::module_& m) {
  py::class_<Problem> cls(m, "Problem", R"(A tuning problem to evaluate points of, for an
optimiser written in Python (docs/python.md). Arguments as fotune.tune's: case and gains (the
base gain set the space varies), space and objective (file paths or dicts; objective None: ISE
over [0, T]), conditions ("none" or a condition list), constraint_mode ("hard" | "penalty"),
penalty_weight, filter, T (the case's horizon otherwise), threads (1..1024; None: every core).
Points are in optimiser coordinates: a log-scaled coordinate is ln v (-ln(-v) on a negative
range), a linear one v itself (p.labels names them, p.bounds bounds them).)");
  cls.def(
      py::init([](const Case& c, const Gains& gains, const py::object& space,
                  const py::object& objective, const std::string& conditions,
                  const std::string& constraint_mode, double penalty_weight,
                  const std::string& filter, std::optional<double> T, std::optional<int> threads) {
        if (threads) {
          util::Problems problems;
          util::CheckThreads(problems, "threads", *threads);
          if (*threads == 0) problems.Add("threads", "0 must be >= 1 (None: all cores)");
          util::ThrowIfProblems(problems);
        }
        return std::make_unique<Problem>(
            MakeTuningProblem(c, gains, space, objective, conditions, constraint_mode,
                              penalty_weight, filter, T),
            threads.value_or(0));
      }),
      py::arg("case"), py::arg("gains"), py::arg("space"), py::arg("objective") = py::none(),
      py::arg("conditions") = "ab,bb", py::arg("constraint_mode") = "hard",
      py::arg("penalty_weight") = 1e3, py::arg("filter") = "nonlinear", py::arg("T") = py::none(),
      py::arg("threads") = py::none());
  cls.def_property_readonly("dimension", &Problem::dimension, "the number of coordinates");
  cls.def_property_readonly(
      "labels",
      [](const Problem& p) {
        std::vector<std::string> labels;
        for (const auto& c : p.problem().space().coordinates()) labels.push_back(c.label);
        return labels;
      },
      "the coordinates' labels (\"c[0]\", \"etab[*]\", ...), in x's order");
  cls.def_property_readonly(
      "bounds",
      [](const Problem& p) {
        return py::make_tuple(NumpyVector(p.lower()), NumpyVector(p.upper()));
      },
      "(lower, upper): numpy arrays of the bounds in optimiser coordinates");
  cls.def(
      "evaluate",
      [](Problem& p, const py::object& x) { return EvaluationDict(p.Evaluate(p.Point(x, false))); },
      py::arg("x"),
      R"(Evaluates point x (inside p.bounds; outside raises ValueError): {"cost", "objective",
"feasible", "failed", "failure", "margins", "metrics", "parts", "rhs_evals", "batched", and for a
robust objective "scenarios", "yield", "failed_scenarios"}. Releases the GIL.)");
  cls.def(
      "evaluate_many",
      [](Problem& p, const py::object& X, bool batch) {
        const std::vector<std::vector<double>> points = p.Points(X);
        py::list out;
        for (const tuning::Evaluation& e : p.EvaluateMany(points, batch)) {
          out.append(EvaluationDict(e));
        }
        return out;
      },
      py::arg("X"), py::arg("batch") = true,
      R"(Evaluates every row of the 2-D array X: a list of evaluate's dicts in row order. batch:
the rows' simulations run as the lanes of batched passes (8 rows to a pass, when the case
allows: "batched" tells) and differ from evaluate's by the batch's rounding; batch=False: each
row as evaluate does, the same bits. The same bits at any thread count. Releases the GIL.)");
  cls.def(
      "gains_of",
      [](const Problem& p, const py::object& x) {
        return Gains{p.problem().space().ToGains(p.Point(x, true)), nullptr};
      },
      py::arg("x"), "the Gains of point x (any finite x of p.dimension entries)");
  cls.def(
      "x_of",
      [](const Problem& p, const Gains& gains) {
        if (gains.gains.order() != p.problem().space().order()) {
          throw std::invalid_argument(
              fmt::format("gains: the gain set is for n = {}, the space "
                          "has n = {}",
                          gains.gains.order(), p.problem().space().order()));
        }
        return NumpyVector(p.problem().space().FromGains(gains.gains));
      },
      py::arg("gains"),
      "the point of a gain set (numpy array; not clamped, so it may lie outside p.bounds)");
}

}  // namespace fotune::python
