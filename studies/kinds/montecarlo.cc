// The montecarlo kind: every trial is one draw of the uncertain case run with the study's gains;
// the summary is the yield with its Wilson interval, metric spreads and the S_1 envelope.
#include <fmt/format.h>

#include "studies/kinds/kind.h"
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
  s.write_outputs = [](const fs::path& out, const json& summary, const TrialRecords&) {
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
  s.figures = [](const fs::path& out, const json&) {
    GnuplotFigures f{kStudyPlotPreamble, {}};
    AddTrialsHistogram(out, "metrics.ise", f);
    f.script +=
        "set output 'envelope.png'\nset title 'y - y_d over the samples'\nset xlabel 't [s]'\n"
        "set ylabel 'y - y_d' noenhanced\nplot 'envelope.csv' every ::1 using 1:2:6 with "
        "filledcurves "
        "fc rgb '#d0d8f0' title 'min-max', '' every ::1 using 1:3:5 with filledcurves fc rgb "
        "'#8098d0' title '5-95%', '' every ::1 using 1:4 with lines lw 2 lc rgb '#203060' "
        "title 'median'\n";
    f.files.push_back("envelope.png");
    return f;
  };
  return s;
}

}  // namespace fotune::studies
