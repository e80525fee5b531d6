// The certificate kind: fresh-sample verification of a gain set (certificate.h). Every trial is
// one draw of the verification stream run with the study's gains; the summary is the montecarlo
// summary with Wilson and Clopper-Pearson bounds at the section's confidence and the failing
// samples' drawn values; write_outputs writes certified_gains.json, the study's gain file with
// provenance.certificate added (the input is not modified). A study seed equal to the gain set's
// design seed (provenance.objective.definition.robust.seed) is refused.
#include "studies/kinds/certificate.h"

#include <fmt/format.h>

#include "studies/kinds/kind.h"
#include "studies/kinds/report_util.h"
#include "studies/kinds/sampling.h"
#include "studies/kinds/stats.h"
#include "tuning/export.h"
#include "util/atomic_file.h"
#include "util/seed.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr uint64_t kGamma = 0x9e3779b97f4a7c15ULL;  // splitmix64's increment (util/seed.h)

// gamma^-1 mod 2^64 (Newton: each step doubles the correct low bits; gamma * gamma = 1 mod 8).
uint64_t InverseOfGamma() {
  uint64_t x = kGamma;
  for (int i = 0; i < 6; ++i) x *= 2 - kGamma * x;
  return x;
}

// The gain set's design scenarios (a robust tuning's provenance): {seed, samples, and
// scenario_bound when the provenance has one}, or null.
json DesignOf(const json& gains) {
  const json* p = &gains;
  for (const char* key : {"provenance", "objective", "definition", "robust"}) {
    if (!p->is_object() || !p->contains(key)) return nullptr;
    p = &(*p)[key];
  }
  if (!p->is_object() || !p->contains("seed") || !(*p)["seed"].is_number_integer() ||
      (*p)["seed"].get<int64_t>() < 0) {
    return nullptr;
  }
  json design = {{"seed", (*p)["seed"]}, {"samples", p->value("samples", 32)}};
  const json& robust = gains["provenance"].value("robust", json::object());
  if (robust.is_object() && robust.contains("scenario_bound")) {
    design["scenario_bound"] = robust["scenario_bound"];
  }
  return design;
}

// Refuses a verification seed that could reproduce a design scenario of the gain set.
void CheckFresh(const StudyInputs& c, int samples, const json& design) {
  if (design.is_null()) return;
  const uint64_t seed = design["seed"].get<uint64_t>();
  const std::string field = c.gains_file + ": provenance.objective.definition.robust.seed";
  if (seed == c.seed) {
    throw std::invalid_argument(
        fmt::format("study.seed: {} is the design seed of the gain set ({}); the certificate's "
                    "samples must be fresh: choose another seed",
                    c.seed, field));
  }
  if (SharesADrawWithDesign(c.seed, samples, seed, design["samples"].get<int>())) {
    throw std::invalid_argument(fmt::format(
        "study.seed: {} draws a seed of a design scenario of the gain set ({} = {}): choose "
        "another seed",
        c.seed, field, seed));
  }
}

// provenance.certificate of certified_gains.json: what was drawn and the result's bounds.
json CertificateBlock(const StudyInputs& c, const json& section, const json& design) {
  return {{"study", c.name},
          {"case", c.case_file},
          {"seed", c.seed},
          {"stream", fmt::format("splitmix64(seed, {} + j)", kVerificationStream)},
          {"uncertainty", section.value("uncertainty", json::object())},
          {"pass", section.value("pass", json::object())},
          {"design", design},
          {"fotune",
           {{"version", tuning::FotuneVersion()}, {"git_commit", tuning::FotuneGitCommit()}}}};
}

// The block with the result's counts and bounds.
json WithResult(json block, const json& result) {
  for (const char* key :
       {"samples", "passed", "yield", "confidence", "wilson", "clopper_pearson",
        "target_lower_bound", "target_met", "samples_needed_if_all_pass", "failing"}) {
    if (result.contains(key)) block[key] = result[key];
  }
  return block;
}

}  // namespace

uint64_t VerificationSeed(uint64_t seed, int index) {
  return util::SplitMix64Seed(seed, kVerificationStream + index);
}

bool SharesADrawWithDesign(uint64_t seed, int samples, uint64_t design_seed, int design_samples) {
  // s + g (K + j + 1) = d + g (i + 1)  <=>  K + j - i = g^-1 (d - s) mod 2^64.
  const uint64_t m = InverseOfGamma() * (design_seed - seed);
  const uint64_t lo = static_cast<uint64_t>(kVerificationStream) - (design_samples - 1);
  const uint64_t hi = static_cast<uint64_t>(kVerificationStream) + (samples - 1);
  return samples > 0 && design_samples > 0 && m >= lo && m <= hi;
}

json CertificateResult(const std::vector<const json*>& samples, double envelope_dt,
                       double confidence, double target) {
  json out = SampleSummary(samples, envelope_dt);
  const int total = out["samples"].get<int>(), passed = out["passed"].get<int>();
  out["confidence"] = confidence;
  out["target_lower_bound"] = target;
  out["samples_needed_if_all_pass"] = {
      {"wilson", WilsonSamplesFor(target, confidence)},
      {"clopper_pearson", ClopperPearsonSamplesFor(target, confidence)}};
  if (total > 0) {
    const auto [wlo, whi] = WilsonInterval(passed, total, NormalQuantile((1 + confidence) / 2));
    const auto [clo, chi] = ClopperPearsonInterval(passed, total, confidence);
    out["wilson"] = {wlo, whi};
    out["clopper_pearson"] = {clo, chi};
    out["target_met"] = wlo >= target;
  }
  json listed = json::array();
  for (const json* s : samples) {
    if ((*s)["pass"].get<bool>() || listed.size() >= kCertificateListedFailures) continue;
    listed.push_back({{"index", (*s)["index"]},
                      {"draw_seed", (*s)["draw_seed"]},
                      {"failed_checks", (*s)["failed_checks"]},
                      {"sample", (*s)["sample"]}});
  }
  out["failing"] = {{"count", total - passed}, {"samples", listed}};
  return out;
}

LoadedStudy LoadCertificate(const StudyInputs& c, const io::JsonReader& in) {
  const io::JsonReader m(in.Raw("certificate"), in.PathOf("certificate"));
  const SamplingSpec spec = ReadSamplingSpec(m, 400, c.spec(), kCertificateMaxSamples);
  const double confidence = m.Number("confidence", 0.95);
  const double target = m.Number("target_lower_bound", 0.99);
  for (const auto& [key, value] :
       {std::pair{"confidence", confidence}, {"target_lower_bound", target}}) {
    if (!(value > 0 && value < 1)) {
      throw std::invalid_argument(fmt::format("{}: {} is outside (0, 1)", m.PathOf(key), value));
    }
  }
  m.Finish();
  const json gains_json = c.inputs["study.gains"];
  const json design = DesignOf(gains_json);
  CheckFresh(c, spec.samples, design);
  const double envelope_dt = spec.envelope_dt_s;
  LoadedStudy s;
  s.study.trial_count = spec.samples;
  s.study.run = [base = c.spec(), gains = c.gains, filter = c.filter, spec,
                 seed = c.seed](const TrialContext& t) {
    json desc;
    const uint64_t draw_seed = VerificationSeed(seed, t.index);
    const io::CaseSpec drawn = Perturb(base, spec.uncertainty, draw_seed, desc);
    json r = RunSample(drawn, gains, filter, spec.pass, spec.envelope_dt_s);
    r["sample"] = desc;
    r["index"] = t.index;
    r["draw_seed"] = draw_seed;
    return r;
  };
  s.study.summarize = [envelope_dt, confidence, target, design](const TrialRecords& trials) {
    json result = CertificateResult(OkResults(trials), envelope_dt, confidence, target);
    result["design"] = design;
    return result;
  };
  s.write_outputs = [block = CertificateBlock(c, in.Raw("certificate"), design), gains_json](
                        const fs::path& out, const json& summary, const TrialRecords&,
                        const json&) {
    WriteEnvelope(out / "envelope.csv", summary["result"]);
    json certified = gains_json;
    certified["provenance"]["certificate"] = WithResult(block, summary["result"]);
    util::WriteFileAtomically(out / "certified_gains.json", certified.dump(2) + "\n");
    return std::vector<std::string>{(out / "envelope.csv").string(),
                                    (out / "certified_gains.json").string()};
  };
  s.summary_lines = [](const json& result) {
    std::vector<std::string> lines;
    if (!result.contains("wilson")) return lines;
    const double confidence = result["confidence"].get<double>();
    lines.push_back(fmt::format(
        "certificate: {} of {} fresh samples pass (yield {:.4f}); {:g}% lower bounds: Wilson "
        "{:.4f}, Clopper-Pearson {:.4f}; target {:g} {} (a Wilson lower bound of the target needs "
        ">= {} samples, all passing)",
        result["passed"].get<int>(), result["samples"].get<int>(), result["yield"].get<double>(),
        100 * confidence, result["wilson"][0].get<double>(),
        result["clopper_pearson"][0].get<double>(), result["target_lower_bound"].get<double>(),
        result["target_met"].get<bool>() ? "met" : "NOT met",
        result["samples_needed_if_all_pass"]["wilson"].get<int>()));
    if (result.contains("design") && result["design"].contains("scenario_bound")) {
      const json& b = result["design"]["scenario_bound"];
      lines.push_back(fmt::format(
          "scenario bound of the design: N {} drawn scenarios, d {} coordinates, k {} violated: "
          "epsilon {:.4g} at beta {:g} (convex theory; a guide for this non-convex design)",
          b.value("scenarios", 0), b.value("coordinates", 0), b.value("violated", 0),
          b.value("epsilon", 1.0), b.value("beta", 0.0)));
    }
    for (const json& f : result["failing"]["samples"]) {
      if (lines.size() > 6) break;
      lines.push_back(fmt::format("  failing sample {}: {} (drawn: {})", f["index"].get<int>(),
                                  f["failed_checks"].dump(), f["sample"].dump()));
    }
    return lines;
  };
  s.figures = [pass = spec.pass, horizon = c.spec().solver.final_time_s](const fs::path&,
                                                                         const json&) {
    return EnvelopesFigure({{"envelope.csv", "fresh samples", /*min_max=*/true}}, pass, horizon,
                           "envelope.png");
  };
  return s;
}

ReportPart ReportCertificate(const StudyReportInput& in) {
  ReportPart part;
  const json result = report::Obj(in.summary, "result");
  const json& definition = in.header["definition"];
  const auto pass = report::PassOf(report::Obj(definition["study"], "certificate"));
  ReportSection s{"study: certificate", {}};
  s.Paragraph(report::PassText(pass));
  s.Table(report::SampleTable({{"certified gains", result}}));
  ReportTable bounds{{"quantity", "value"}, {}, "", ""};
  const auto interval = [&](const char* key) {
    const json v = result.value(key, json::array());
    return v.size() == 2 ? fmt::format("[{}, {}]", report::Num(v[0].get<double>()),
                                       report::Num(v[1].get<double>()))
                         : std::string("-");
  };
  bounds.rows.push_back({"confidence", report::Cell(result.value("confidence", json()))});
  bounds.rows.push_back({"Wilson", interval("wilson")});
  bounds.rows.push_back({"Clopper-Pearson", interval("clopper_pearson")});
  bounds.rows.push_back(
      {"target lower bound", report::Cell(result.value("target_lower_bound", json()))});
  bounds.rows.push_back({"target met (Wilson)", report::Cell(result.value("target_met", json()))});
  bounds.rows.push_back(
      {"samples needed if all pass (Wilson, Clopper-Pearson)",
       fmt::format(
           "{}, {}",
           report::Cell(report::Obj(result, "samples_needed_if_all_pass").value("wilson", json())),
           report::Cell(report::Obj(result, "samples_needed_if_all_pass")
                            .value("clopper_pearson", json())))});
  bounds.rows.push_back(
      {"failing samples", report::Cell(report::Obj(result, "failing").value("count", json()))});
  s.Table(std::move(bounds));
  s.Figures(EnvelopesFigure({{"envelope.csv", "fresh samples"}}, pass, report::Horizon(in.header)),
            {"S1 envelope over the fresh samples with the pass bounds"});
  if (definition["inputs"].contains("study.gains") && result.contains("yield")) {
    part.yields.push_back({definition["inputs"]["study.gains"],
                           report::YieldText(result) + " (" + in.label + ", fresh samples)"});
  }
  s.Table(report::StudyProvenance(in.header));
  part.sections.push_back(std::move(s));
  return part;
}

}  // namespace fotune::studies
