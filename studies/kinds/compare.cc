// The compare kind: every trial is one draw of the uncertain case run with every variant (a gain
// set and/or filter); the summary is the montecarlo summary per variant, the figure the
// variants' S_1 envelopes with the pass bounds; the report shows them and gives each nonlinear
// variant's yield to the gain-set table's row of the same gain file.
#include <fmt/format.h>

#include "sim/io/gain_file.h"
#include "sim/model/metrics.h"
#include "studies/kinds/gnuplot_script.h"
#include "studies/kinds/kind.h"
#include "studies/kinds/report_util.h"
#include "studies/kinds/sampling.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Variant {
  std::string name;
  model::GainSet gains;
  model::FilterKind filter;
};

std::vector<Variant> ReadVariants(const StudyInputs& c, const io::JsonReader& m) {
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
    if (v.Has("gains")) var.gains = io::LoadGainFile(c.Input(v.String("gains"), v.PathOf("gains")));
    if (var.gains.order() != c.spec().order()) {
      throw std::invalid_argument(v.PathOf("gains") + ": gain set order differs from the case");
    }
    v.Finish();
    for (const auto& other : variants) {
      if (other.name == var.name) {
        throw std::invalid_argument(fmt::format("{}: '{}' is already the name of another variant",
                                                v.PathOf("name"), var.name));
      }
    }
    variants.push_back(var);
  }
  return variants;
}

}  // namespace

GnuplotFigures EnvelopesFigure(const std::vector<EnvelopeCurve>& curves,
                               const std::vector<std::pair<std::string, double>>& pass,
                               double horizon_s, const std::string& output) {
  static constexpr const char* kColours[] = {"#3060c0", "#d06020", "#209040", "#a030a0"};
  GnuplotFigures f{kStudyPlotPreamble, {output}};
  std::string plot, others, thresholds;
  for (size_t k = 0; k < curves.size(); ++k) {
    const std::string file = GnuplotQuoted(curves[k].file);
    const char* colour = kColours[k % 4];
    if (curves[k].min_max) {
      plot += fmt::format(
          "{0}{1} skip 1 using 1:2:6 with filledcurves fs transparent solid 0.12 noborder lc rgb "
          "'{2}' title {3} noenhanced, ",
          k ? ", " : "", file, colour, GnuplotQuoted(curves[k].name + ": min-max"));
    }
    plot += fmt::format(
        "{0}{1} skip 1 using 1:3:5 with filledcurves fs transparent solid 0.25 noborder lc rgb "
        "'{2}' title {3} noenhanced, {1} skip 1 using 1:4 with lines lw 2 lc rgb '{2}' title {4} "
        "noenhanced",
        k && !curves[k].min_max ? ", " : "", file, colour,
        GnuplotQuoted(curves[k].name + ": 5-95%"), GnuplotQuoted(curves[k].name + ": median"));
  }
  int bound_index = 0;
  for (const auto& [metric, bound] : pass) {
    double from = -1;
    if (metric == "max_abs_s1_tail") from = horizon_s / 2;
    if (metric == "max_abs_s1_after") from = model::MetricOptions{}.settle_time_s;
    if (from < 0) {
      others += fmt::format("{}{} <= {:g}", others.empty() ? "" : ", ", metric, bound);
      continue;
    }
    ++bound_index;
    thresholds +=
        fmt::format("pass{0}(x) = x >= {1:.10g} ? {2:.10g} : 1/0\n", bound_index, from, bound);
    plot += fmt::format(
        ", pass{0}(x) with lines dt 2 lw 2 lc rgb 'black' title {1} noenhanced, -pass{0}(x) with "
        "lines dt 2 lw 2 lc rgb 'black' notitle",
        bound_index, GnuplotQuoted(fmt::format("pass: |S_1| <= {:g} ({})", bound, metric)));
  }
  const std::string title =
      std::string(curves.size() > 1 ? "S_1 = y - y_d over the samples, by variant"
                                    : "S_1 = y - y_d over the samples") +
      (others.empty() ? std::string() : " (pass also needs " + others + ")");
  f.script += fmt::format(
      "set output {}\nset title {} noenhanced\nset xlabel 't [s]'\n"
      "set ylabel 'y - y_d' noenhanced\nset samples 1000\nset key top right\n{}plot {}\n",
      GnuplotQuoted(output), GnuplotQuoted(title), thresholds, plot);
  return f;
}

LoadedStudy LoadCompare(const StudyInputs& c, const io::JsonReader& in) {
  const io::JsonReader m(in.Raw("compare"), in.PathOf("compare"));
  const SamplingSpec spec = ReadSamplingSpec(m, 64, c.spec());
  const std::vector<Variant> variants = ReadVariants(c, m);
  m.Finish();
  const double envelope_dt = spec.envelope_dt_s;
  LoadedStudy s;
  s.study.trial_count = spec.samples;
  s.study.run = [base = c.spec(), variants, spec, envelope_dt](const TrialContext& t) {
    json desc;
    const io::CaseSpec drawn = Perturb(base, spec.uncertainty, t.seed, desc);
    json out = {{"sample", desc}, {"variants", json::object()}};
    for (const auto& v : variants) {
      out["variants"][v.name] = RunSample(drawn, v.gains, v.filter, spec.pass, envelope_dt);
    }
    return out;
  };
  std::vector<std::string> names;
  for (const auto& v : variants) names.push_back(v.name);
  s.study.summarize = [names, envelope_dt](const TrialRecords& trials) {
    json out = json::object();
    for (const auto& name : names) {
      std::vector<const json*> results;
      for (const json* r : OkResults(trials)) results.push_back(&(*r)["variants"][name]);
      out[name] = SampleSummary(results, envelope_dt);
    }
    return out;
  };
  s.write_outputs = [names](const fs::path& out, const json& summary, const TrialRecords&,
                            const json&) {
    std::vector<std::string> files;
    for (const auto& name : names) {
      const fs::path p = out / fmt::format("envelope_{}.csv", name);
      WriteEnvelope(p, summary["result"][name]);
      files.push_back(p.string());
    }
    return files;
  };
  // By variant name (the order of summary.json's "result").
  s.summary_lines = [](const json& result) {
    std::vector<std::string> lines;
    for (const auto& [name, v] : result.items()) {
      if (!v.contains("yield")) continue;
      const json* median = nullptr;
      if (v.contains("metrics") && v["metrics"].contains("ise") &&
          v["metrics"]["ise"].contains("median") && v["metrics"]["ise"]["median"].is_number()) {
        median = &v["metrics"]["ise"]["median"];
      }
      lines.push_back(
          median
              ? fmt::format("{}: {}, median ISE {:.6g}", name, YieldText(v), median->get<double>())
              : fmt::format("{}: {}, median ISE n/a (no sample reached T)", name, YieldText(v)));
    }
    return lines;
  };
  s.figures = [names, pass = spec.pass, horizon = c.spec().solver.final_time_s](const fs::path&,
                                                                                const json&) {
    std::vector<EnvelopeCurve> curves;
    for (const auto& name : names) curves.push_back({fmt::format("envelope_{}.csv", name), name});
    return EnvelopesFigure(curves, pass, horizon);
  };
  return s;
}

ReportPart ReportCompare(const StudyReportInput& in) {
  ReportPart part;
  const json result = report::Obj(in.summary, "result");
  const json& definition = in.header["definition"];
  const json section = report::Obj(definition["study"], "compare");
  const auto pass = report::PassOf(section);
  const json& inputs = definition["inputs"];
  const json variants = section.value("variants", json::array());
  std::vector<std::pair<std::string, json>> rows;
  std::vector<EnvelopeCurve> curves;
  for (size_t k = 0; k < variants.size(); ++k) {
    const std::string name = variants.at(k).value("name", std::string());
    if (!result.contains(name)) continue;
    rows.emplace_back(name, result[name]);
    if (fs::exists(in.dir / fmt::format("envelope_{}.csv", name))) {
      curves.push_back({fmt::format("envelope_{}.csv", name), name});
    }
    const std::string key = fmt::format("study.compare.variants[{}].gains", k);
    const json gains = inputs.contains(key) ? inputs[key] : inputs.value("study.gains", json());
    if (variants[k].value("filter", std::string("nonlinear")) == "nonlinear" && !gains.is_null()) {
      part.yields.push_back(
          {gains, report::YieldText(result[name]) + " (" + in.label + ", " + name + ")"});
    }
  }
  ReportSection s{"study: compare", {}};
  s.Paragraph(report::PassText(pass));
  s.Table(report::SampleTable(rows));
  if (!curves.empty()) {
    s.Figures(EnvelopesFigure(curves, pass, report::Horizon(in.header)),
              {"S1 envelopes by variant with the pass bounds"});
  }
  s.Table(report::StudyProvenance(in.header));
  part.sections.push_back(std::move(s));
  return part;
}

}  // namespace fotune::studies
