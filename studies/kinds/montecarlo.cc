// The montecarlo kind: every trial is one draw of the uncertain case run with the study's gains;
// the summary is the yield with its Wilson interval, metric spreads and the S_1 envelope; the
// report shows them with the envelope and the ISE histogram, and gives the yield to the gain-set
// table's row of the same gain file.
#include <fmt/format.h>

#include "studies/kinds/kind.h"
#include "studies/kinds/report_util.h"
#include "studies/kinds/sampling.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

LoadedStudy LoadMonteCarlo(const StudyInputs& c, const io::JsonReader& in) {
  const io::JsonReader m(in.Raw("montecarlo"), in.PathOf("montecarlo"));
  const SamplingSpec spec = ReadSamplingSpec(m, 256, c.spec());
  m.Finish();
  const double envelope_dt = spec.envelope_dt_s;
  LoadedStudy s;
  s.study.trial_count = spec.samples;
  s.study.run = [base = c.spec(), gains = c.gains, filter = c.filter, spec](const TrialContext& t) {
    json desc;
    const io::CaseSpec drawn = Perturb(base, spec.uncertainty, t.seed, desc);
    json r = RunSample(drawn, gains, filter, spec.pass, spec.envelope_dt_s);
    r["sample"] = desc;
    return r;
  };
  s.study.summarize = [envelope_dt](const TrialRecords& trials) {
    return SampleSummary(OkResults(trials), envelope_dt);
  };
  s.write_outputs = [](const fs::path& out, const json& summary, const TrialRecords&, const json&) {
    WriteEnvelope(out / "envelope.csv", summary["result"]);
    return std::vector<std::string>{(out / "envelope.csv").string()};
  };
  s.summary_lines = [](const json& result) {
    std::vector<std::string> lines;
    if (result.contains("yield")) {
      lines.push_back(
          fmt::format("{} over {} samples", YieldText(result), result["samples"].get<int>()));
    }
    return lines;
  };
  s.figures = [pass = spec.pass, horizon = c.spec().solver.final_time_s](const fs::path& out,
                                                                         const json&) {
    GnuplotFigures f = EnvelopesFigure({{"envelope.csv", "samples", /*min_max=*/true}}, pass,
                                       horizon, "envelope.png");
    AddTrialsHistogram(out, "metrics.ise", f);
    return f;
  };
  return s;
}

ReportPart ReportMonteCarlo(const StudyReportInput& in) {
  ReportPart part;
  const json result = report::Obj(in.summary, "result");
  const json& definition = in.header["definition"];
  const auto pass = report::PassOf(report::Obj(definition["study"], "montecarlo"));
  ReportSection s{"study: montecarlo", {}};
  s.Paragraph(report::PassText(pass));
  s.Table(report::SampleTable({{"study gains", result}}));
  GnuplotFigures f =
      EnvelopesFigure({{"envelope.csv", "samples"}}, pass, report::Horizon(in.header));
  AddTrialsHistogram(in.dir, "metrics.ise", f);
  s.Figures(std::move(f),
            {"S1 envelope over the samples with the pass bounds", "ISE over the samples"});
  if (definition["inputs"].contains("study.gains")) {
    part.yields.push_back(
        {definition["inputs"]["study.gains"], report::YieldText(result) + " (" + in.label + ")"});
  }
  s.Table(report::StudyProvenance(in.header));
  part.sections.push_back(std::move(s));
  return part;
}

}  // namespace fotune::studies
