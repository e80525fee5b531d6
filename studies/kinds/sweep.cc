// The sweep kind: every trial is one point of a grid over one or two coordinates of the space
// (the others at the base gains), with its cost and every condition margin; sweep_grid.csv holds
// the grid, and the figures are its heatmaps (two axes) or curves (one axis), in the report too
// under the summary's scalars.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "studies/kinds/gnuplot_script.h"
#include "studies/kinds/kind.h"
#include "studies/kinds/report_util.h"
#include "studies/kinds/stats.h"
#include "tuning/conditions.h"
#include "tuning/feasibility.h"
#include "util/atomic_file.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

SweepAxis AxisOf(const tuning::Coordinate& k) {
  return {k.label, k.scale == tuning::Scale::kLog, k.upper < 0};
}

// How a sweep axis is drawn from column `column` of sweep_grid.csv: a log-scaled coordinate on
// a logarithmic axis (a negative one, such as an observer pole, as -value), else linear.
struct AxisPlot {
  std::string value;  // gnuplot's using expression
  std::string label;  // quoted
  bool log = false;
};

AxisPlot PlotAxis(const SweepAxis& k, int column) {
  if (!k.log) return {std::to_string(column), GnuplotQuoted(k.label)};
  if (k.negative) {
    return {fmt::format("(-${})", column), GnuplotQuoted("-" + k.label + " (log axis)"), true};
  }
  return {std::to_string(column), GnuplotQuoted(k.label + " (log axis)"), true};
}

}  // namespace

std::vector<SweepAxis> SweepAxesOf(const nlohmann::json& result) {
  std::vector<SweepAxis> axes;
  if (!result.is_object() || !result.contains("axes") || !result["axes"].is_array()) return axes;
  for (const json& a : result["axes"]) {
    if (!a.is_object() || !a.contains("coordinate") || !a["coordinate"].is_string()) return {};
    const json scale = a.value("scale", json());
    const json upper = a.value("upper", json());
    axes.push_back({a["coordinate"].get<std::string>(), scale.is_string() && scale == "log",
                    upper.is_number() && upper.get<double>() < 0});
  }
  if (axes.size() > 2) return {};
  return axes;
}

GnuplotFigures SweepFigures(const std::vector<SweepAxis>& sweep_axes) {
  GnuplotFigures f{kStudyPlotPreamble, {}};
  if (sweep_axes.empty() || sweep_axes.size() > 2) return f;
  std::vector<AxisPlot> axes;
  for (size_t a = 0; a < sweep_axes.size(); ++a) {
    axes.push_back(PlotAxis(sweep_axes[a], static_cast<int>(a) + 1));
  }
  const auto logscale = [](const AxisPlot& axis, const char* name) {
    return fmt::format("{}set logscale {}\n", axis.log ? "" : "un", name);
  };
  if (axes.size() == 2) {
    for (const auto& [column, name] : {std::pair{3, "cost"}, std::pair{4, "smallest_margin"}}) {
      f.script += fmt::format(
          "set output 'heatmap_{0}.png'\nset title '{0} over the grid' noenhanced\n"
          "set xlabel {1} noenhanced\nset ylabel {2} noenhanced\n{5}{6}set view map\n"
          "set pm3d map corners2color c1\nset autoscale fix\nunset key\n"
          "splot 'sweep_grid.csv' skip 1 using {3}:{4}:{7} with pm3d\n",
          name, axes[0].label, axes[1].label, axes[0].value, axes[1].value, logscale(axes[0], "x"),
          logscale(axes[1], "y"), column);
      f.files.push_back(fmt::format("heatmap_{}.png", name));
    }
  } else {
    f.script += fmt::format(
        "set output 'sweep.png'\nset xlabel {0} noenhanced\n{1}set ylabel 'cost'\nset y2label "
        "'smallest margin'\nset y2tics\nset autoscale xfix\nplot 'sweep_grid.csv' skip 1 using "
        "{2}:2 with "
        "linespoints title 'cost', '' skip 1 using {2}:3 axes x1y2 with linespoints title "
        "'smallest margin'\n",
        axes[0].label, logscale(axes[0], "x"), axes[0].value);
    f.files.push_back("sweep.png");
  }
  return f;
}

LoadedStudy LoadSweep(const StudyInputs& c, const io::JsonReader& in) {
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
  s.study.summarize = [index, points, problem](const TrialRecords& trials) {
    json axes = json::array();
    for (size_t a = 0; a < index.size(); ++a) {
      const tuning::Coordinate& k = problem->space().coordinates()[static_cast<size_t>(index[a])];
      axes.push_back({{"coordinate", k.label},
                      {"points", points[a]},
                      {"scale", k.scale == tuning::Scale::kLog ? "log" : "linear"},
                      {"lower", k.lower},
                      {"upper", k.upper}});
    }
    std::vector<double> costs;
    for (const auto& t : trials) {
      if (t && t->ok && !t->result["failed"].get<bool>())
        costs.push_back(t->result["cost"].get<double>());
    }
    return json{{"axes", axes}, {"cost", Spread(costs)}};
  };
  s.write_outputs = [index, problem, problem_points0 = points[0]](
                        const fs::path& out, const json&, const TrialRecords& trials, const json&) {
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
  s.summary_lines = [](const json&) { return std::vector<std::string>{}; };
  // From sweep_grid.csv: columns coordinate(s), cost, smallest_margin.
  s.figures = [index, problem](const fs::path&, const json&) {
    std::vector<SweepAxis> axes;
    for (int i : index)
      axes.push_back(AxisOf(problem->space().coordinates()[static_cast<size_t>(i)]));
    return SweepFigures(axes);
  };
  return s;
}

ReportPart ReportSweep(const StudyReportInput& in) {
  const json result = report::Obj(in.summary, "result");
  ReportTable scalars{{"result", "value"}, {}, "kv", ""};
  for (const auto& [k, v] : result.items()) {
    if (!v.is_array()) scalars.rows.push_back({k, report::Cell(v)});
  }
  ReportSection s{"study: sweep", {}};
  s.Table(std::move(scalars));
  const std::vector<SweepAxis> axes = SweepAxesOf(result);
  if (!axes.empty() && fs::exists(in.dir / "sweep_grid.csv")) {
    s.Figures(SweepFigures(axes),
              axes.size() == 2
                  ? std::vector<std::string>{"Cost over the grid",
                                             "Smallest condition margin over the grid"}
                  : std::vector<std::string>{"Cost and smallest margin along the axis"});
  }
  s.Table(report::StudyProvenance(in.header));
  ReportPart part;
  part.sections.push_back(std::move(s));
  return part;
}

}  // namespace fotune::studies
