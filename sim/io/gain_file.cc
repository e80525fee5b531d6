#include "sim/io/gain_file.h"

#include <fmt/format.h>

#include <stdexcept>

#include "sim/io/json_reader.h"

namespace fotune::io {

model::GainSet GainSetFromJson(const nlohmann::json& json, const std::string& path) {
  const JsonReader in(json, path);
  model::GainSet g;
  g.c = in.PositiveNumbers("c");
  const int n = static_cast<int>(g.c.size());
  if (n < 2)
    throw std::invalid_argument(
        fmt::format("{}.c: has {} entries, the order n must be >= 2", path, n));
  g.a = in.PositiveNumbers("a", n);
  g.r = in.Numbers("r", n);
  g.zeta = in.PositiveNumbers("zeta", n - 1);
  g.zeta1 = in.PositiveNumbers("zeta1", n - 1);
  g.zetab1 = in.PositiveNumbers("zetab1", n - 1);
  g.eta = in.PositiveNumbers("eta", n);
  g.etab = in.PositiveNumbers("etab", n);
  g.b01 = in.Positive("b01");
  g.b02 = in.Positive("b02");
  g.b1 = in.PositiveNumbers("b1", n);
  g.b2 = in.PositiveNumbers("b2", n);
  g.b3 = in.PositiveNumbers("b3", n);
  g.b4 = in.PositiveNumbers("b4", n);
  g.b15 = in.Positive("b15");
  g.b16 = in.Positive("b16");
  g.omega = in.Has("omega") ? in.Positive("omega") : 0.1;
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
  if (const std::string problems = model::Validate(g, n); !problems.empty()) {
    throw std::invalid_argument(problems);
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
  j["c"] = g.c;
  j["a"] = g.a;
  j["r"] = g.r;
  j["zeta"] = g.zeta;
  j["zeta1"] = g.zeta1;
  j["zetab1"] = g.zetab1;
  j["eta"] = g.eta;
  j["etab"] = g.etab;
  j["b01"] = g.b01;
  j["b02"] = g.b02;
  j["b1"] = g.b1;
  j["b2"] = g.b2;
  j["b3"] = g.b3;
  j["b4"] = g.b4;
  j["b15"] = g.b15;
  j["b16"] = g.b16;
  j["omega"] = g.omega;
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
