#include "studies/kinds/study_file.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "studies/engine/tables.h"
#include "tuning/ceres_backend.h"
#include "tuning/conditions.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/nlopt_backend.h"
#include "tuning/problem.h"
#include "util/atomic_file.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

std::pair<double, double> WilsonInterval(int passed, int total, double z) {
  if (total <= 0) throw std::invalid_argument("WilsonInterval: total must be > 0");
  const double n = total, p = passed / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

namespace {

// What every kind shares: the case, the gain set, the space and objective, resolved.
struct Common {
  std::string name, kind, case_file, gains_file;
  uint64_t seed = 1;
  std::optional<io::CaseSpec> case_spec;  // set by LoadStudy before any kind is built
  model::GainSet gains;
  std::optional<tuning::Space> space;
  tuning::Objective objective;
  model::FilterKind filter = model::FilterKind::kNonlinear;
  // The JSON of every file the study reads, by the JSON path that names it ("study.case"): part
  // of the fingerprint, so that editing a referenced file cannot mix old and new trials.
  mutable json inputs = json::object();
  const io::CaseSpec& spec() const { return *case_spec; }
  // Resolves `file` against `folder` and records its JSON under `key`.
  std::string Input(const fs::path& folder, const std::string& file, const std::string& key) const;
};

struct Uncertainty {
  double plant_pct = 0, amplitude_pct = 0, frequency_pct = 0, phase_rad = 0, x0_abs = 0;
  bool has_alpha = false;
  double alpha_lo = 0, alpha_hi = 0;
};

std::string Resolve(const fs::path& folder, const std::string& file) {
  const fs::path p(file);
  return (p.is_absolute() ? p : folder / p).lexically_normal().string();
}

std::string Common::Input(const fs::path& folder, const std::string& file,
                          const std::string& key) const {
  const std::string path = Resolve(folder, file);
  inputs[key] = io::ReadJsonFile(path, key + ": file");
  return path;
}

Uncertainty ReadUncertainty(const io::JsonReader& parent) {
  Uncertainty u;
  if (!parent.Has("uncertainty")) return u;
  const io::JsonReader r(parent.Raw("uncertainty"), parent.PathOf("uncertainty"));
  auto nonneg = [&](const char* key) {
    const double v = r.Number(key, 0.0);
    if (v < 0)
      throw std::invalid_argument(fmt::format("{}: must be >= 0, got {}", r.PathOf(key), v));
    return v;
  };
  u.plant_pct = nonneg("plant_parameters_pct");
  u.amplitude_pct = nonneg("disturbance_amplitude_pct");
  u.frequency_pct = nonneg("disturbance_frequency_pct");
  u.phase_rad = nonneg("disturbance_phase_rad");
  u.x0_abs = nonneg("x0_abs");
  if (r.Has("alpha")) {
    const std::vector<double> a = r.Numbers("alpha", 2);
    if (!(a[0] > 0 && a[0] <= a[1] && a[1] <= 1)) {
      throw std::invalid_argument(
          fmt::format("{}: must be [lo, hi] with 0 < lo <= hi <= 1, got [{}, {}]",
                      r.PathOf("alpha"), a[0], a[1]));
    }
    u.has_alpha = true;
    u.alpha_lo = a[0];
    u.alpha_hi = a[1];
  }
  r.Finish();
  return u;
}

// The scalar metrics a pass spec may bound.
const std::vector<std::string> kPassMetrics = {"ise",
                                               "iae",
                                               "itae",
                                               "itse",
                                               "control_energy",
                                               "observer_error_ise",
                                               "rms_s1_tail",
                                               "max_abs_s1_tail",
                                               "max_abs_u",
                                               "rms_u_tail"};

std::vector<std::pair<std::string, double>> ReadPass(const io::JsonReader& parent) {
  std::vector<std::pair<std::string, double>> pass;
  if (!parent.Has("pass")) return pass;
  const io::JsonReader r(parent.Raw("pass"), parent.PathOf("pass"));
  for (const auto& m : kPassMetrics) {
    if (r.Has(m)) pass.emplace_back(m, r.Positive(m));
  }
  r.Finish();
  return pass;
}

// One draw of the uncertain case, and its description.
io::CaseSpec Perturb(const io::CaseSpec& base, const Uncertainty& u, uint64_t seed, json& desc) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  io::CaseSpec s = base;
  std::vector<model::DisturbanceTerm> d = base.plant.disturbances();
  for (auto& term : d) {
    if (!term.expression.empty()) continue;
    term.amplitude *= 1 + u.amplitude_pct / 100 * unit(rng);
    term.frequency_rad_s *= 1 + u.frequency_pct / 100 * unit(rng);
    term.phase_rad += u.phase_rad * unit(rng);
  }
  if (base.plant.is_builtin()) {
    std::vector<double> p = base.plant.parameters();
    for (double& v : p) v *= 1 + u.plant_pct / 100 * unit(rng);
    s.plant = model::Plant::ChuaHartley(d, p);
    desc["plant_parameters"] = p;
  } else {
    s.plant.mutable_disturbances() = d;
  }
  for (int i = 0; i < s.x0.size(); ++i) s.x0[i] += u.x0_abs * unit(rng);
  if (u.has_alpha) {
    s.alpha = u.alpha_lo + (u.alpha_hi - u.alpha_lo) * 0.5 * (unit(rng) + 1);
    s.solver.alpha = s.alpha;
  }
  json dj = json::array();
  for (const auto& term : d) {
    dj.push_back({{"amplitude", term.amplitude},
                  {"frequency_rad_s", term.frequency_rad_s},
                  {"phase_rad", term.phase_rad}});
  }
  desc["disturbances"] = dj;
  desc["x0"] = std::vector<double>(s.x0.data(), s.x0.data() + s.x0.size());
  desc["alpha"] = s.alpha;
  return s;
}

// Metrics of one run, the pass verdict and the sampled S_1 = y - y_d.
json RunSample(const io::CaseSpec& spec, const model::GainSet& gains, model::FilterKind filter,
               const std::vector<std::pair<std::string, double>>& pass, double envelope_dt) {
  const model::ClosedLoop loop(spec.plant, gains, spec.reference, spec.alpha, filter);
  model::SimulationOptions so;
  so.record_trace = false;
  const model::SimulationResult r = model::Simulate(loop, spec.x0, spec.solver, so);
  json metrics = r.metrics.ToJson();
  for (const char* drop : {"wall_time_s", "message", "max_obs_err_tail"}) metrics.erase(drop);
  bool ok = !r.metrics.diverged;
  json failed = json::array();
  for (const auto& [name, bound] : pass) {
    if (!(metrics[name].get<double>() <= bound)) {
      ok = false;
      failed.push_back(name);
    }
  }
  if (r.metrics.diverged) failed.push_back("diverged");
  const int stride = std::max(1, static_cast<int>(std::lround(envelope_dt / spec.solver.step_s)));
  std::vector<double> envelope;
  for (size_t k = 0; k < r.series.s1.size(); k += static_cast<size_t>(stride)) {
    envelope.push_back(r.series.s1[k]);
  }
  return {{"metrics", metrics}, {"pass", ok}, {"failed_checks", failed}, {"s1", envelope}};
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double at = q * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - lo) * (v[hi] - v[lo]);
}

json Spread(const std::vector<double>& v) {
  if (v.empty()) return json(nullptr);
  double mean = 0;
  for (double x : v) mean += x;
  mean /= v.size();
  double var = 0;
  for (double x : v) var += (x - mean) * (x - mean);
  return {{"count", v.size()},
          {"min", Quantile(v, 0)},
          {"q05", Quantile(v, 0.05)},
          {"q25", Quantile(v, 0.25)},
          {"median", Quantile(v, 0.5)},
          {"q75", Quantile(v, 0.75)},
          {"q95", Quantile(v, 0.95)},
          {"max", Quantile(v, 1)},
          {"mean", mean},
          {"std", v.size() > 1 ? std::sqrt(var / (v.size() - 1)) : 0.0}};
}

// Yield, metric spreads and S_1 envelopes of a set of sample results.
json SampleSummary(const std::vector<const json*>& samples, double envelope_dt) {
  int passed = 0;
  std::map<std::string, std::vector<double>> values;
  std::vector<std::vector<double>> s1;
  for (const json* s : samples) {
    if ((*s)["pass"].get<bool>()) ++passed;
    for (const auto& m : {"ise", "iae", "max_abs_s1_tail", "rms_s1_tail", "max_abs_u"}) {
      if (!(*s)["metrics"]["diverged"].get<bool>())
        values[m].push_back((*s)["metrics"][m].get<double>());
    }
    s1.push_back((*s)["s1"].get<std::vector<double>>());
  }
  json out;
  const int total = static_cast<int>(samples.size());
  out["samples"] = total;
  out["passed"] = passed;
  if (total > 0) {
    const auto [lo, hi] = WilsonInterval(passed, total);
    out["yield"] = static_cast<double>(passed) / total;
    out["yield_ci95"] = {lo, hi};
  }
  for (const auto& [name, v] : values) out["metrics"][name] = Spread(v);
  // Envelope over the samples that reached T (same length).
  size_t length = 0;
  for (const auto& v : s1) length = std::max(length, v.size());
  json env = json::array();
  for (size_t k = 0; k < length; ++k) {
    std::vector<double> at;
    for (const auto& v : s1) {
      if (v.size() == length) at.push_back(v[k]);
    }
    env.push_back({k * envelope_dt, Quantile(at, 0), Quantile(at, 0.05), Quantile(at, 0.5),
                   Quantile(at, 0.95), Quantile(at, 1)});
  }
  out["envelope_columns"] = {"t", "min", "q05", "median", "q95", "max"};
  out["envelope"] = env;
  return out;
}

void WriteEnvelope(const fs::path& path, const json& summary) {
  std::string csv = "t,min,q05,median,q95,max\n";
  for (const auto& row : summary["envelope"]) {
    for (size_t c = 0; c < row.size(); ++c)
      csv += fmt::format("{}{:.10g}", c ? "," : "", row[c].get<double>());
    csv += "\n";
  }
  util::WriteFileAtomically(path, csv);
}

std::vector<const json*> OkResults(const std::vector<std::optional<TrialRecord>>& trials) {
  std::vector<const json*> out;
  for (const auto& t : trials) {
    if (t && t->ok) out.push_back(&t->result);
  }
  return out;
}

tuning::TuningProblem MakeProblem(const Common& c, const io::CaseSpec& spec,
                                  tuning::ConstraintOptions constraints) {
  return tuning::TuningProblem(spec, *c.space, c.objective, std::move(constraints), c.filter);
}

json MarginsJson(const std::vector<std::pair<std::string, double>>& margins) {
  json j = json::object();
  for (const auto& [k, v] : margins) j[k] = v;
  return j;
}

// --- multistart ---------------------------------------------------------------------------
LoadedStudy Multistart(const Common& c, const io::JsonReader& in) {
  if (!c.space) throw std::invalid_argument("study.space: is required for kind multistart");
  const io::JsonReader m(in.Raw("multistart"), in.PathOf("multistart"));
  const int starts = m.Integer("starts", 8, 1, 100000);
  std::vector<std::string> optimizers = {"nlopt:LN_COBYLA"};
  if (m.Has("optimizers")) {
    const json& o = m.Raw("optimizers");
    if (!o.is_array() || o.empty()) {
      throw std::invalid_argument(
          fmt::format("{}: must be a non-empty array", m.PathOf("optimizers")));
    }
    optimizers.clear();
    for (size_t k = 0; k < o.size(); ++k) {
      const std::string path = fmt::format("{}[{}]", m.PathOf("optimizers"), k);
      if (!o[k].is_string()) throw std::invalid_argument(path + ": must be a string");
      const std::string name = o[k].get<std::string>();
      if (name != "ceres") {
        tuning::NloptOptions probe;
        probe.algorithm = name.starts_with("nlopt:") ? name.substr(6) : "?";
        if (!probe.Validate().empty()) {
          throw std::invalid_argument(fmt::format("{}: '{}' must be ceres or nlopt:NAME ({})", path,
                                                  name,
                                                  fmt::join(tuning::NloptAlgorithmNames(), ", ")));
        }
      }
      optimizers.push_back(name);
    }
  }
  const int max_evals = m.Integer("max_evals", 100, 1, 10000000);
  tuning::ConstraintOptions constraints;
  const std::string conditions = m.String("conditions", "none");
  if (conditions != "none")
    constraints.conditions = tuning::ParseConditionList(conditions, c.spec().order());
  constraints.mode =
      tuning::ConstraintModeFromName(m.Choice("constraint_mode", {"hard", "penalty"}, "hard"));
  m.Finish();
  for (const auto& o : optimizers) {
    if (o == "ceres" && !c.objective.IsLeastSquares()) {
      throw std::invalid_argument(
          "study.multistart.optimizers: ceres needs a least-squares objective");
    }
  }

  auto problem = std::make_shared<tuning::TuningProblem>(MakeProblem(c, c.spec(), constraints));
  LoadedStudy s;
  s.study.trial_count = starts;
  s.study.run = [problem, optimizers, max_evals](const TrialContext& t) {
    const tuning::Space& space = problem->space();
    std::mt19937_64 rng(t.seed);
    std::vector<double> x0;
    const auto lo = space.LowerBounds(), hi = space.UpperBounds();
    for (size_t k = 0; k < lo.size(); ++k) {
      x0.push_back(std::uniform_real_distribution<double>(lo[k], hi[k])(rng));
    }
    const std::string optimizer = optimizers[static_cast<size_t>(t.index) % optimizers.size()];
    tuning::Tracker tracker;
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation start = problem->Evaluate(x0, ws);
    tracker.Record(start);
    if (optimizer == "ceres") {
      tuning::CeresOptions o;
      o.max_evaluations = max_evals;
      o.threads = 1;  // trials run in parallel already
      tuning::RunCeres(*problem, x0, o, tracker);
    } else {
      tuning::NloptOptions o;
      o.algorithm = optimizer.substr(6);
      o.max_evaluations = max_evals;
      o.seed = static_cast<unsigned>(t.seed);
      tuning::RunNlopt(*problem, x0, o, tracker);
    }
    tuning::Evaluation best;
    tracker.Best(best);
    json parts = json::object();
    for (const auto& [k, v] : best.parts) parts[k] = v;
    return json{{"optimizer", optimizer},
                {"start_cost", start.cost},
                {"cost", best.cost},
                {"objective", best.objective},
                {"feasible", best.feasible},
                {"evaluations", tracker.count()},
                {"parts", parts},
                {"margins", MarginsJson(best.margins)},
                {"x", best.x},
                {"parameters", space.PointToJson(best.x)}};
  };
  s.study.summarize = [](const std::vector<std::optional<TrialRecord>>& trials) {
    std::vector<double> costs;
    int best = -1, feasible = 0;
    double best_cost = INFINITY;
    for (const auto& t : trials) {
      if (!t || !t->ok) continue;
      const double cost = t->result["cost"].get<double>();
      costs.push_back(cost);
      if (t->result["feasible"].get<bool>()) {
        ++feasible;
        if (cost < best_cost) {
          best_cost = cost;
          best = t->trial;
        }
      }
    }
    json out = {{"feasible_trials", feasible}, {"cost", Spread(costs)}};
    out["best_trial"] = best >= 0 ? json(best) : json(nullptr);
    if (best >= 0) out["best"] = trials[static_cast<size_t>(best)]->result;
    return out;
  };
  s.write_outputs = [problem, case_file = c.case_file](const fs::path& out, const json& summary,
                                                       const TrialRecords&) {
    std::vector<std::string> files;
    const json& result = summary["result"];
    if (!result.contains("best") || result["best"].is_null()) return files;
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation best =
        problem->Evaluate(result["best"]["x"].get<std::vector<double>>(), ws);
    tuning::Provenance p{case_file,
                         "multistart: " + result["best"]["optimizer"].get<std::string>(),
                         json::object(),
                         result["best"]["evaluations"].get<int>(),
                         0.0,
                         0,
                         best.feasible ? "feasible" : "infeasible"};
    const json gains = tuning::BestGainsJson(*problem, best, p);
    util::WriteFileAtomically(out / "best_gains.json", gains.dump(2) + "\n");
    files.push_back((out / "best_gains.json").string());
    return files;
  };
  return s;
}

// --- sweep --------------------------------------------------------------------------------
LoadedStudy Sweep(const Common& c, const io::JsonReader& in) {
  if (!c.space) throw std::invalid_argument("study.space: is required for kind sweep");
  const io::JsonReader sw(in.Raw("sweep"), in.PathOf("sweep"));
  const json& axes = sw.Raw("axes");
  if (!axes.is_array() || axes.empty() || axes.size() > 2) {
    throw std::invalid_argument(fmt::format("{}: must list one or two axes", sw.PathOf("axes")));
  }
  const auto& coords = c.space->coordinates();
  std::vector<int> index, points;
  for (size_t a = 0; a < axes.size(); ++a) {
    const io::JsonReader ax(axes[a], fmt::format("{}[{}]", sw.PathOf("axes"), a));
    const std::string label = ax.String("coordinate");
    const auto it = std::find_if(coords.begin(), coords.end(),
                                 [&](const tuning::Coordinate& k) { return k.label == label; });
    if (it == coords.end()) {
      std::vector<std::string> labels;
      for (const auto& k : coords) labels.push_back(k.label);
      throw std::invalid_argument(
          fmt::format("{}: '{}' is not a coordinate of the space (valid: {})",
                      ax.PathOf("coordinate"), label, fmt::join(labels, ", ")));
    }
    index.push_back(static_cast<int>(it - coords.begin()));
    points.push_back(ax.Integer("points", 9, 2, 1000));
    ax.Finish();
  }
  sw.Finish();
  tuning::ConstraintOptions constraints;
  constraints.conditions = tuning::ParseConditionList("all", c.spec().order());
  auto problem = std::make_shared<tuning::TuningProblem>(MakeProblem(c, c.spec(), constraints));
  const std::vector<double> base = c.space->Clamp(c.space->FromGains(c.gains));
  LoadedStudy s;
  int total = 1;
  for (int p : points) total *= p;
  s.study.trial_count = total;
  s.study.run = [problem, index, points, base](const TrialContext& t) {
    std::vector<double> x = base;
    const auto lo = problem->LowerBounds(), hi = problem->UpperBounds();
    int rest = t.index;
    json at = json::object();
    for (size_t a = 0; a < index.size(); ++a) {
      const int k = rest % points[a];
      rest /= points[a];
      const size_t i = static_cast<size_t>(index[a]);
      x[i] = lo[i] + (hi[i] - lo[i]) * k / (points[a] - 1);
      at[problem->space().coordinates()[i].label] =
          problem->space().coordinates()[i].FromOptimizer(x[i]);
    }
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation e = problem->Evaluate(x, ws);
    const tuning::ConditionReport report = tuning::CheckConditions(problem->space().ToGains(x));
    json raw = json::object();
    for (const auto& [k, v] : report.Margins()) raw[k] = std::isfinite(v) ? json(v) : json(nullptr);
    return json{{"coordinates", at},
                {"cost", e.objective},
                {"failed", e.failed},
                {"smallest_margin", tuning::SmallestMargin(e)},
                {"margins", MarginsJson(e.margins)},
                {"raw_margins", raw}};
  };
  s.study.summarize = [index, points,
                       problem](const std::vector<std::optional<TrialRecord>>& trials) {
    json axes = json::array();
    for (size_t a = 0; a < index.size(); ++a) {
      axes.push_back(
          {{"coordinate", problem->space().coordinates()[static_cast<size_t>(index[a])].label},
           {"points", points[a]}});
    }
    std::vector<double> costs;
    for (const auto& t : trials) {
      if (t && t->ok && !t->result["failed"].get<bool>())
        costs.push_back(t->result["cost"].get<double>());
    }
    return json{{"axes", axes}, {"cost", Spread(costs)}};
  };
  s.write_outputs = [index, problem, problem_points0 = points[0]](const fs::path& out, const json&,
                                                                  const TrialRecords& trials) {
    // sweep_grid.csv: the grid's coordinates, cost and smallest margin, by trial index.
    const auto& coords = problem->space().coordinates();
    std::string csv;
    for (int i : index) csv += coords[static_cast<size_t>(i)].label + ",";
    csv += "cost,smallest_margin\n";
    // Axis 0 varies fastest; a blank line after each of its runs lets gnuplot draw a surface.
    const int run = index.size() == 2 ? problem_points0 : 0;
    for (size_t trial = 0; trial < trials.size(); ++trial) {
      if (trials[trial] && trials[trial]->ok) {
        const json& r = trials[trial]->result;
        for (int i : index) {
          csv += fmt::format("{:.10g},",
                             r["coordinates"][coords[static_cast<size_t>(i)].label].get<double>());
        }
        csv += fmt::format("{:.10g},{:.10g}\n", r["cost"].get<double>(),
                           r["smallest_margin"].get<double>());
      }
      if (run > 0 && (trial + 1) % static_cast<size_t>(run) == 0) csv += "\n";
    }
    util::WriteFileAtomically(out / "sweep_grid.csv", csv);
    return std::vector<std::string>{(out / "sweep_grid.csv").string()};
  };
  return s;
}

// --- montecarlo and compare ---------------------------------------------------------------
LoadedStudy MonteCarlo(const Common& c, const io::JsonReader& in) {
  const io::JsonReader m(in.Raw("montecarlo"), in.PathOf("montecarlo"));
  const int samples = m.Integer("samples", 256, 1, 10000000);
  const Uncertainty u = ReadUncertainty(m);
  const auto pass = ReadPass(m);
  const double envelope_dt = m.Number("envelope_dt_s", 0.1);
  if (!(envelope_dt > 0)) throw std::invalid_argument(m.PathOf("envelope_dt_s") + ": must be > 0");
  m.Finish();
  LoadedStudy s;
  s.study.trial_count = samples;
  s.study.run = [spec = c.spec(), gains = c.gains, filter = c.filter, u, pass,
                 envelope_dt](const TrialContext& t) {
    json desc;
    const io::CaseSpec drawn = Perturb(spec, u, t.seed, desc);
    json r = RunSample(drawn, gains, filter, pass, envelope_dt);
    r["sample"] = desc;
    return r;
  };
  s.study.summarize = [envelope_dt](const std::vector<std::optional<TrialRecord>>& trials) {
    return SampleSummary(OkResults(trials), envelope_dt);
  };
  s.write_outputs = [](const fs::path& out, const json& summary, const TrialRecords&) {
    WriteEnvelope(out / "envelope.csv", summary["result"]);
    return std::vector<std::string>{(out / "envelope.csv").string()};
  };
  return s;
}

LoadedStudy Compare(const Common& c, const io::JsonReader& in, const fs::path& folder) {
  const io::JsonReader m(in.Raw("compare"), in.PathOf("compare"));
  const int samples = m.Integer("samples", 64, 1, 10000000);
  const Uncertainty u = ReadUncertainty(m);
  const auto pass = ReadPass(m);
  const double envelope_dt = m.Number("envelope_dt_s", 0.1);
  struct Variant {
    std::string name;
    model::GainSet gains;
    model::FilterKind filter;
  };
  std::vector<Variant> variants;
  const json& vj = m.Raw("variants");
  if (!vj.is_array() || vj.size() < 2) {
    throw std::invalid_argument(m.PathOf("variants") + ": must list at least two variants");
  }
  for (size_t k = 0; k < vj.size(); ++k) {
    const io::JsonReader v(vj[k], fmt::format("{}[{}]", m.PathOf("variants"), k));
    Variant var{
        v.FileName("name"), c.gains,
        model::FilterKindFromName(v.Choice("filter", {"nonlinear", "linear"}, "nonlinear"))};
    if (v.Has("gains")) {
      var.gains = io::LoadGainFile(c.Input(folder, v.String("gains"), v.PathOf("gains")));
    }
    if (var.gains.order() != c.spec().order()) {
      throw std::invalid_argument(v.PathOf("gains") + ": gain set order differs from the case");
    }
    v.Finish();
    for (const auto& other : variants) {
      if (other.name == var.name) {
        throw std::invalid_argument(
            fmt::format("{}: '{}' is already the name of another variant", v.PathOf("name"),
                        var.name));
      }
    }
    variants.push_back(var);
  }
  m.Finish();
  LoadedStudy s;
  s.study.trial_count = samples;
  s.study.run = [spec = c.spec(), variants, u, pass, envelope_dt](const TrialContext& t) {
    json desc;
    const io::CaseSpec drawn = Perturb(spec, u, t.seed, desc);
    json out = {{"sample", desc}, {"variants", json::object()}};
    for (const auto& v : variants) {
      out["variants"][v.name] = RunSample(drawn, v.gains, v.filter, pass, envelope_dt);
    }
    return out;
  };
  std::vector<std::string> names;
  for (const auto& v : variants) names.push_back(v.name);
  s.study.summarize = [names, envelope_dt](const std::vector<std::optional<TrialRecord>>& trials) {
    json out = json::object();
    for (const auto& name : names) {
      std::vector<const json*> results;
      for (const json* r : OkResults(trials)) results.push_back(&(*r)["variants"][name]);
      out[name] = SampleSummary(results, envelope_dt);
    }
    return out;
  };
  s.write_outputs = [names](const fs::path& out, const json& summary, const TrialRecords&) {
    std::vector<std::string> files;
    for (const auto& name : names) {
      const fs::path p = out / fmt::format("envelope_{}.csv", name);
      WriteEnvelope(p, summary["result"][name]);
      files.push_back(p.string());
    }
    return files;
  };
  return s;
}

}  // namespace

LoadedStudy LoadStudy(const std::string& file) {
  const json j = io::ReadJsonFile(file, "study file");
  const fs::path folder = fs::path(file).parent_path();
  try {
    const io::JsonReader in(j, "study");
    Common c;
    c.name = in.FileName("name", fs::path(file).stem().string());
    c.kind = in.Choice("kind", {"multistart", "sweep", "montecarlo", "compare"}, "");
    const double seed = in.Number("seed", 1);
    if (!(seed >= 0) || seed != std::floor(seed) || seed > 9.0e15) {
      throw std::invalid_argument(fmt::format("study.seed: must be an integer >= 0, got {}", seed));
    }
    c.seed = static_cast<uint64_t>(seed);
    in.String("description", "");
    c.case_file = c.Input(folder, in.String("case"), in.PathOf("case"));
    c.case_spec = io::LoadCaseFile(c.case_file);
    if (in.Has("horizon_s")) {
      c.case_spec->solver.final_time_s = in.Positive("horizon_s");
      if (const std::string p = c.case_spec->solver.Validate(); !p.empty()) {
        throw std::invalid_argument("study.horizon_s: " + p);
      }
    }
    c.gains_file = c.Input(folder, in.String("gains"), in.PathOf("gains"));
    c.gains = io::LoadGainFile(c.gains_file);
    if (c.gains.order() != c.spec().order()) {
      throw std::invalid_argument(fmt::format("study.gains: n = {} differs from the case's n = {}",
                                              c.gains.order(), c.spec().order()));
    }
    if (in.Has("space")) {
      c.space =
          tuning::Space::Load(c.Input(folder, in.String("space"), in.PathOf("space")), c.gains);
    }
    if (in.Has("objective")) {
      c.objective =
          tuning::Objective::Load(c.Input(folder, in.String("objective"), in.PathOf("objective")));
    }
    c.filter = model::FilterKindFromName(in.Choice("filter", {"nonlinear", "linear"}, "nonlinear"));
    LoadedStudy s;
    if (c.kind == "multistart") s = Multistart(c, in);
    if (c.kind == "sweep") s = Sweep(c, in);
    if (c.kind == "montecarlo") s = MonteCarlo(c, in);
    if (c.kind == "compare") s = Compare(c, in, folder);
    in.Finish();
    s.kind = c.kind;
    s.folder = folder;
    s.study.name = c.name;
    s.study.seed = c.seed;
    s.study.definition = {{"study", j}, {"inputs", c.inputs}};
    return s;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("study file '{}': {}", file, e.what()));
  }
}

}  // namespace fotune::studies
