// The registry of study kinds: adding a kind is one entry here (see kind.h).
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <stdexcept>

#include "studies/kinds/kind.h"
#include "studies/kinds/report_util.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

const std::vector<StudyKind>& StudyKinds() {
  static const std::vector<StudyKind> kinds = {
      {"multistart", LoadMultistart, ReportMultistart},
      {"sweep", LoadSweep, ReportSweep},
      {"montecarlo", LoadMonteCarlo, ReportMonteCarlo},
      {"compare", LoadCompare, ReportCompare},
      {"pareto", LoadPareto, ReportPareto},
      {"certificate", LoadCertificate, ReportCertificate},
  };
  return kinds;
}

std::vector<std::string> StudyKindNames() {
  std::vector<std::string> names;
  for (const StudyKind& kind : StudyKinds()) names.emplace_back(kind.name);
  return names;
}

std::optional<StudyReportInput> ReadStudyReportInput(const fs::path& dir,
                                                     const std::string& label) {
  if (!fs::exists(dir / "trials.jsonl") || !fs::exists(dir / "summary.json")) return std::nullopt;
  json header = report::ReadFirstLineJson(dir / "trials.jsonl");
  if (!header.is_object() || !header.contains("fotune_journal") || !header.contains("definition"))
    return std::nullopt;
  json definition = report::Obj(header, "definition");
  definition["study"] = report::Obj(definition, "study");
  definition["inputs"] = report::Obj(definition, "inputs");
  header["definition"] = std::move(definition);
  return StudyReportInput{dir, label, std::move(header), report::ReadJson(dir / "summary.json")};
}

namespace {

// The report of `input` by the kind its header names; a note for an unknown kind.
ReportPart ReportOf(const StudyReportInput& input) {
  const json& study = input.header["definition"]["study"];
  const json kind_name = study.value("kind", json());
  const auto& kinds = StudyKinds();
  const auto kind = std::find_if(kinds.begin(), kinds.end(), [&](const StudyKind& k) {
    return kind_name.is_string() && k.name == kind_name.get<std::string>();
  });
  if (kind != kinds.end()) return kind->report(input);
  ReportPart part;
  ReportSection& s = part.sections.emplace_back();
  s.kind = "study: " + report::Cell(kind_name);
  s.Paragraph(ReportSpan{fmt::format("A study of kind {}, which this fotune does not know (it "
                                     "knows {}): not reported.",
                                     report::Cell(kind_name), fmt::join(StudyKindNames(), ", ")),
                         Tone::kNote});
  s.Table(report::StudyProvenance(input.header));
  return part;
}

}  // namespace

ReportPart StudyReport(const fs::path& dir, const std::string& label) {
  report::ForgetFilesRead();
  try {
    const std::optional<StudyReportInput> input = ReadStudyReportInput(dir, label);
    return input ? ReportOf(*input) : ReportPart{};
  } catch (const json::exception& e) {
    throw std::invalid_argument(
        fmt::format("{}: a result file there ({}) does not hold what fotune writes ({})",
                    dir.string(), report::FilesRead(), e.what()));
  }
}

}  // namespace fotune::studies
