#include "sim/io/gain_file.h"

#include <fmt/format.h>

#include <stdexcept>

#include "sim/io/json_reader.h"

namespace fotune::io {

model::GainSet GainSetFromJson(const nlohmann::json& json, const std::string& path) {
  const JsonReader in(json, path);
  model::GainSet g;
  // The order comes from c (every other vector is sized from it).
  const int n = static_cast<int>(in.PositiveNumbers("c").size());
  if (n < 2)
    throw std::invalid_argument(
        fmt::format("{}.c: has {} entries, the order n must be >= 2", path, n));
  for (const model::GainField& f : model::GainFields()) {
    if (f.vector != nullptr) {
      const int size = f.Size(n);
      g.*(f.vector) = f.positive ? in.PositiveNumbers(f.name, size) : in.Numbers(f.name, size);
    } else if (!f.optional || in.Has(f.name)) {
      g.*(f.scalar) = f.positive ? in.Positive(f.name) : in.Number(f.name);
    }
  }
  g.Q = Eigen::MatrixXd::Identity(n, n);
  if (in.Has("Q")) {
    const nlohmann::json& q = in.Raw("Q");
    const std::string qpath = in.PathOf("Q");
    if (q.is_string()) {
      if (q.get<std::string>() != "identity") {
        throw std::invalid_argument(
            fmt::format("{}: must be \"identity\" or an {}x{} array of arrays", qpath, n, n));
      }
    } else {
      if (!q.is_array() || q.size() != static_cast<size_t>(n)) {
        throw std::invalid_argument(
            fmt::format("{}: must be \"identity\" or an {}x{} array of arrays", qpath, n, n));
      }
      for (int i = 0; i < n; ++i) {
        const std::string row = fmt::format("{}[{}]", qpath, i);
        if (!q[i].is_array() || q[i].size() != static_cast<size_t>(n)) {
          throw std::invalid_argument(fmt::format("{}: must be an array of {} numbers", row, n));
        }
        for (int j = 0; j < n; ++j) g.Q(i, j) = NumberAt(q[i][j], fmt::format("{}[{}]", row, j));
      }
    }
  }
  if (in.Has("fuzzy")) {
    const JsonReader fuzzy(in.Raw("fuzzy"), in.PathOf("fuzzy"));
    if (fuzzy.Has("centres")) g.fuzzy.centres = fuzzy.Numbers("centres");
    if (fuzzy.Has("width")) g.fuzzy.width = fuzzy.Positive("width");
    if (g.fuzzy.centres.empty()) {
      throw std::invalid_argument(
          fmt::format("{}: must have at least one rule", fuzzy.PathOf("centres")));
    }
    fuzzy.Finish();
  }
  in.Ignore("provenance");
  in.Ignore("description");
  in.Finish();
  if (const util::Problems problems = model::Validate(g, n); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
  return g;
}

model::GainSet LoadGainFile(const std::string& file) {
  const nlohmann::json json = ReadJsonFile(file, "gain file");
  try {
    return GainSetFromJson(json);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("gain file '{}': {}", file, e.what()));
  }
}

nlohmann::json GainSetToJson(const model::GainSet& g) {
  nlohmann::json j;
  for (const model::GainField& f : model::GainFields()) {
    if (f.vector != nullptr) {
      j[f.name] = g.*(f.vector);
    } else {
      j[f.name] = g.*(f.scalar);
    }
  }
  const int n = g.order();
  if (g.Q.size() == 0 || g.Q.isIdentity(0.0)) {
    j["Q"] = "identity";
  } else {
    nlohmann::json q = nlohmann::json::array();
    for (int i = 0; i < n; ++i) {
      nlohmann::json row = nlohmann::json::array();
      for (int k = 0; k < n; ++k) row.push_back(g.Q(i, k));
      q.push_back(row);
    }
    j["Q"] = q;
  }
  j["fuzzy"] = {{"centres", g.fuzzy.centres}, {"width", g.fuzzy.width}};
  return j;
}

}  // namespace fotune::io
