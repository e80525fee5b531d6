// What a study kind is built from, and the registry of kinds. Internal to studies/kinds: the CLI
// sees only LoadedStudy and LoadStudy (study_file.h).
//
// A kind is a loader: from the parts every study file shares (StudyInputs, read by LoadStudy)
// and the study file's reader, it reads its own section ("study.<kind>") and returns a
// LoadedStudy whose functions run a trial, reduce the trials, write the kind's files, give its
// summary lines and its figures. A kind also reports its result directories (`fotune report`):
// from the journal's header and summary.json it returns its sections as data (report_section.h).
// Adding a kind:
//   1. kinds/<kind>.cc defining `LoadedStudy Load<Kind>(const StudyInputs&, const
//   io::JsonReader&)` and `ReportPart Report<Kind>(const StudyReportInput&)`;
//   2. their declarations below;
//   3. one entry {"<kind>", Load<Kind>, Report<Kind>} in StudyKinds() (registry.cc);
//   4. the file in studies/CMakeLists.txt, and a row in docs/studies.md.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/closed_loop.h"
#include "sim/model/gains.h"
#include "studies/kinds/report_section.h"
#include "studies/kinds/study_file.h"
#include "tuning/objective.h"
#include "tuning/problem.h"
#include "tuning/space.h"

namespace fotune::studies {

// What every kind shares: the case, the gain set, the space and objective, resolved by LoadStudy
// before the kind's loader runs.
struct StudyInputs {
  std::string name, kind;
  std::filesystem::path folder;  // of the study file: relative paths resolve from here
  std::string case_file, gains_file;
  uint64_t seed = 1;
  std::optional<io::CaseSpec> case_spec;  // always set when a loader runs
  model::GainSet gains;
  std::optional<tuning::Space> space;  // only when the study file names one
  tuning::Objective objective;         // default: ISE over [0, T]
  model::FilterKind filter = model::FilterKind::kNonlinear;
  // The JSON of every file the study reads, by the JSON path that names it ("study.case"): part
  // of the fingerprint, so that editing a referenced file cannot mix old and new trials.
  mutable nlohmann::json inputs = nlohmann::json::object();

  const io::CaseSpec& spec() const { return *case_spec; }
  // Resolves `file` against `folder`, records its JSON under `key` (a JSON path) and returns the
  // resolved path. Throws std::invalid_argument ("<key>: file ...") when it cannot be read.
  std::string Input(const std::string& file, const std::string& key) const;
};

// Reads the kind's section of `study` (the study file's top-level reader) and builds the study;
// throws std::invalid_argument naming the JSON path. `study.Finish()` is LoadStudy's job.
using KindLoader = LoadedStudy (*)(const StudyInputs& inputs, const io::JsonReader& study);

// The sections, gain-set rows and yields of a result directory of the kind (report_section.h).
// May throw nlohmann::json::exception on a file that is not what fotune writes (StudyReport
// turns it into std::invalid_argument naming the directory).
using KindReport = ReportPart (*)(const StudyReportInput& input);

struct StudyKind {
  std::string_view name;  // the "kind" value and the name of the kind's section
  KindLoader load;
  KindReport report;
};

// Every kind, in the order error messages list them (registry.cc).
const std::vector<StudyKind>& StudyKinds();

LoadedStudy LoadMultistart(const StudyInputs& inputs, const io::JsonReader& study);
LoadedStudy LoadSweep(const StudyInputs& inputs, const io::JsonReader& study);
LoadedStudy LoadMonteCarlo(const StudyInputs& inputs, const io::JsonReader& study);
LoadedStudy LoadCompare(const StudyInputs& inputs, const io::JsonReader& study);
LoadedStudy LoadPareto(const StudyInputs& inputs, const io::JsonReader& study);
LoadedStudy LoadCertificate(const StudyInputs& inputs, const io::JsonReader& study);

ReportPart ReportMultistart(const StudyReportInput& input);  // multistart_report.cc
ReportPart ReportSweep(const StudyReportInput& input);
ReportPart ReportMonteCarlo(const StudyReportInput& input);
ReportPart ReportCompare(const StudyReportInput& input);
ReportPart ReportPareto(const StudyReportInput& input);
ReportPart ReportCertificate(const StudyReportInput& input);

// The journal's header and summary.json of a study result directory, the header's "definition"
// with objects "study" and "inputs"; nullopt when `dir` holds no study journal (trials.jsonl
// whose first line is a journal header, and summary.json). Throws std::invalid_argument when
// summary.json is not JSON.
std::optional<StudyReportInput> ReadStudyReportInput(const std::filesystem::path& dir,
                                                     const std::string& label);

// Helpers more than one kind uses.

// The problem of tuning `inputs`' space over `spec` with its objective and filter.
tuning::TuningProblem MakeProblem(const StudyInputs& inputs, const io::CaseSpec& spec,
                                  tuning::ConstraintOptions constraints);
// {"name": margin, ...} in the given order.
nlohmann::json MarginsJson(const std::vector<std::pair<std::string, double>>& margins);

}  // namespace fotune::studies
