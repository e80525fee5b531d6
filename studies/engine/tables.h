// Tables of trial results: trials.csv (and, in tables.cc, summary.json: StudySummary and
// WriteStudyOutputs of engine.h).
//
// trials.csv has one row per finished trial, sorted by trial index, and the columns
//   trial, seed, ok, error, then the result's scalar fields flattened
// in the order they first appear (by trial index). Flattening: nested objects join keys with '.'
// ("best.cost"), arrays of at most kMaxFlatArray scalars become name[0], name[1], ...; longer
// arrays and arrays holding objects or arrays are left out (they stay in the journal). A result
// that is not an object is one column "result". A cell is empty when a trial lacks the field
// (failed trials have only the first four). Numbers are written as the journal writes them
// (shortest text that reads back to the same double), booleans as true/false, null as empty;
// RFC 4180 quoting where needed. A result field named like a fixed column gets a "result." prefix.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "studies/engine/journal.h"

namespace fotune::studies {

inline constexpr size_t kMaxFlatArray = 32;

// The flattened scalar fields of `value`, in order ("a.b", "v[2]"); `prefix` names `value`
// itself (empty at the top).
std::vector<std::pair<std::string, nlohmann::json>> FlattenScalars(const nlohmann::json& value,
                                                                   const std::string& prefix = "");

// One CSV cell: quoted when it holds a comma, quote, CR or LF.
std::string CsvCell(const std::string& text);

// Writes trials.csv for the finished records (slots by index; empty slots are skipped).
void WriteTrialsCsv(std::ostream& out, const std::vector<std::optional<TrialRecord>>& trials);

}  // namespace fotune::studies
