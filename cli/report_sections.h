// The report's sections of the results that are not studies (`fotune report`): what simulate,
// tune, check and verify write. Each returns the directory's part (studies/kinds/
// report_section.h: sections as data, gain-set rows); the study kinds report their own
// directories (studies::StudyReport). Throw std::invalid_argument naming a file that is not
// JSON, and nlohmann::json::exception on one that does not hold what fotune writes.
#pragma once

#include <filesystem>
#include <string>

#include "studies/kinds/report_section.h"

namespace fotune::cli {

// metrics.json (+ trace.csv, compare_metrics.json, compare_trace.csv) of `fotune simulate`; a
// compared gain set's file is looked for as named and under `root`'s parent.
studies::ReportPart SimulateReport(const std::filesystem::path& dir, const std::string& label,
                                   const std::filesystem::path& root);
// comparison.json of `fotune simulate --filter both`.
studies::ReportPart FilterComparisonReport(const std::filesystem::path& dir);
// check.json of `fotune check`.
studies::ReportPart CheckReport(const std::filesystem::path& dir);
// NAME.txt beside NAME.csv starting "problem ": `fotune verify`'s tables; nothing without one.
studies::ReportPart VerifyReport(const std::filesystem::path& dir);
// summary.json and history.csv (+ best_gains.json, overlay.csv) of `fotune tune`.
studies::ReportPart TuneReport(const std::filesystem::path& dir, const std::string& label);

}  // namespace fotune::cli
