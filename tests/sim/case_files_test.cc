#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "tests/source_path.h"

namespace fotune::io {
namespace {

using fotune::test_support::Source;

nlohmann::json PaperCaseJson() {
  return ReadJsonFile(Source("studies/cases/paper_chua.json"), "case");
}
nlohmann::json PaperGainsJson() {
  return ReadJsonFile(Source("studies/gains/paper.json"), "gains");
}

void ExpectCaseError(const nlohmann::json& j, const std::string& fragment) {
  try {
    CaseSpecFromJson(j);
    FAIL() << "accepted; expected an error containing: " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

void ExpectGainError(const nlohmann::json& j, const std::string& fragment) {
  try {
    GainSetFromJson(j);
    FAIL() << "accepted; expected an error containing: " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(CaseFile, ShippedPaperCaseLoads) {
  const CaseSpec c = LoadCaseFile(Source("studies/cases/paper_chua.json"));
  EXPECT_EQ(c.name, "paper_chua");
  EXPECT_EQ(c.order(), 3);
  EXPECT_TRUE(c.plant.is_builtin());
  EXPECT_DOUBLE_EQ(c.alpha, 0.98);
  EXPECT_DOUBLE_EQ(c.solver.final_time_s, 20.0);
  EXPECT_DOUBLE_EQ(c.solver.step_s, 1e-3);
  EXPECT_EQ(c.solver.method, fde::Method::kPece);
  EXPECT_DOUBLE_EQ(c.x0[1], -2.0);
  EXPECT_DOUBLE_EQ(c.plant.disturbances()[1].frequency_rad_s, 0.5);
  EXPECT_DOUBLE_EQ(c.reference.frequency_rad_s, 2.0);
}

// The shipped expression case is the paper's plant written as muparser strings: the same
// nonlinearity and disturbances at every state and time, up to rounding.
TEST(CaseFile, ShippedExpressionCaseIsThePaperPlant) {
  const CaseSpec builtin = LoadCaseFile(Source("studies/cases/paper_chua.json"));
  const CaseSpec expression = LoadCaseFile(Source("studies/cases/chua_expression.json"));
  ASSERT_FALSE(expression.plant.is_builtin());
  EXPECT_EQ(expression.order(), 3);
  double fb[3], fe[3], db[3], de[3];
  for (const double t : {0.0, 0.7, 3.1, 19.9}) {
    const double x[3] = {0.8 - 0.3 * t, -2.0 + 0.2 * t, 1.0 + t};
    builtin.plant.Nonlinearities(x, fb);
    expression.plant.Nonlinearities(x, fe);
    builtin.plant.Disturbances(t, db);
    expression.plant.Disturbances(t, de);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(fe[i], fb[i], 1e-12 * (1.0 + std::abs(fb[i]))) << "f" << i + 1 << " t " << t;
      EXPECT_NEAR(de[i], db[i], 1e-15) << "d" << i + 1 << " t " << t;
    }
  }
  EXPECT_EQ(expression.x0, builtin.x0);
  EXPECT_EQ(expression.alpha, builtin.alpha);
}

TEST(CaseFile, BadFilesNameTheirJsonPath) {
  nlohmann::json j = PaperCaseJson();
  j["alpha"] = 1.2;
  ExpectCaseError(j, "case.alpha: 1.2 is outside the allowed range (0, 1]");
  j = PaperCaseJson();
  j["x0"][1] = "two";
  ExpectCaseError(j, "case.x0[1]: must be a finite number");
  j = PaperCaseJson();
  j["x0"] = {0.8, -2.0};
  ExpectCaseError(j, "case.disturbances: must be an array of 2 entries");
  j = PaperCaseJson();
  j["horizon"] = 20;
  ExpectCaseError(j, "case.horizon: unknown key");
  j = PaperCaseJson();
  j["reference"]["frequency"] = 2;
  ExpectCaseError(j, "case.reference.frequency: unknown key");
  j = PaperCaseJson();
  j["solver"]["method"] = "rk4";
  ExpectCaseError(
      j, "case.solver.method: unknown value 'rk4' (valid: pi1-explicit, pece, pi2-implicit)");
  j = PaperCaseJson();
  j["disturbances"][2].erase("amplitude");
  ExpectCaseError(j, "case.disturbances[2].amplitude: is required");
  j = PaperCaseJson();
  j["step_s"] = -1;
  ExpectCaseError(j, "case.step_s: -1 must be finite and > 0");
  j = PaperCaseJson();
  j["plant"] = {{"kind", "expression"}, {"f", {"x1", "x1 + x3", "x2"}}};
  ExpectCaseError(j, "case.plant.f[1]: uses x3");
  j = PaperCaseJson();
  j["plant"] = {{"kind", "van-der-pol"}};
  ExpectCaseError(j, "case.plant.kind: unknown value 'van-der-pol'");
}

TEST(CaseFile, ExpressionPlantOfOrderTwo) {
  nlohmann::json j = PaperCaseJson();
  j["plant"] = {{"kind", "expression"}, {"f", {"-x1", "x1*x2"}}};
  j["x0"] = {0.1, 0.2};
  j["disturbances"] = {"0.1*sin(t)", {{"amplitude", 0.2}, {"frequency_rad_s", 3}}};
  const CaseSpec c = CaseSpecFromJson(j);
  EXPECT_EQ(c.order(), 2);
  double d[2];
  c.plant.Disturbances(1.0, d);
  EXPECT_NEAR(d[0], 0.1 * std::sin(1.0), 1e-15);
  EXPECT_NEAR(d[1], 0.2 * std::sin(3.0), 1e-15);
}

// Named parameters are muparser variables of f and d; SetParameters changes what f gives
// without re-parsing, and a copy keeps the values.
TEST(CaseFile, ExpressionPlantParametersEnterFAndD) {
  const CaseSpec c = LoadCaseFile(Source("studies/cases/chain_expression.json"));
  ASSERT_EQ(c.plant.parameter_names(), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(c.plant.parameters(), (std::vector<double>{1.0, 0.5, 2.0}));
  const double x[3] = {0.3, -0.4, 0.7};
  double f[3];
  c.plant.Nonlinearities(x, f);
  EXPECT_NEAR(f[0], -0.3 + 0.5 * std::sin(0.3), 1e-15);
  EXPECT_NEAR(f[2], -2.0 * 0.7, 1e-15);
  model::Plant changed = c.plant;
  changed.SetParameters({2.0, 0.0, 3.0});
  const model::Plant copy = changed;
  for (const model::Plant* p : std::vector<const model::Plant*>{&changed, &copy}) {
    p->Nonlinearities(x, f);
    EXPECT_NEAR(f[0], -0.6, 1e-15);
    EXPECT_NEAR(f[1], 0.6 + 0.4, 1e-15);
    EXPECT_NEAR(f[2], -2.1, 1e-15);
  }
  EXPECT_THROW(changed.SetParameters({1.0}), std::invalid_argument);
  // The amplitude factor of a string disturbance: d_2 = 0.3 cos(2t).
  double d[3];
  c.plant.Disturbances(0.4, d);
  EXPECT_NEAR(d[1], 0.3 * std::cos(0.8), 1e-15);
  EXPECT_NEAR(d[0], 0.2 * std::sin(0.4), 1e-15);
  // A parameter in a disturbance counts as used.
  nlohmann::json j = ReadJsonFile(Source("studies/cases/chain_expression.json"), "case");
  j["plant"]["parameters"]["w"] = 3;
  j["disturbances"][2] = "0.1 * sin(w * t)";
  const CaseSpec w = CaseSpecFromJson(j);
  w.plant.Disturbances(0.4, d);
  EXPECT_NEAR(d[2], 0.1 * std::sin(1.2), 1e-15);
}

TEST(CaseFile, BadExpressionParametersNameTheirJsonPath) {
  const nlohmann::json base = ReadJsonFile(Source("studies/cases/chain_expression.json"), "case");
  nlohmann::json j = base;
  j["plant"]["parameters"]["unused"] = 1;
  ExpectCaseError(j, "case.plant.parameters.unused: is not used by any f or disturbance");
  j = base;
  j["plant"]["parameters"]["b"] = "half";
  ExpectCaseError(j, "case.plant.parameters.b: must be a finite number");
  j = base;
  j["plant"]["parameters"] = {1, 2};
  ExpectCaseError(j, "case.plant.parameters: must be an object of named numbers");
  for (const char* taken : {"t", "x2", "sin", "_pi"}) {
    j = base;
    j["plant"]["parameters"][taken] = 1;
    ExpectCaseError(j, fmt::format("case.plant.parameters.{}: '{}' is taken", taken, taken));
  }
  j = base;
  j["plant"]["parameters"]["2k"] = 1;
  ExpectCaseError(j, "case.plant.parameters.2k: '2k' is not a name");
  j = base;
  j["plant"]["f"][0] = "-k * x1";
  ExpectCaseError(j, "case.plant.f[0]: uses unknown variable 'k'");
  j = base;
  j["disturbances"][1] = {{"expression", "cos(t)"}, {"frequency_rad_s", 2}};
  ExpectCaseError(j, "case.disturbances[1].frequency_rad_s: unknown key");
  j = base;
  j["disturbances"][1] = {{"expression", ""}};
  ExpectCaseError(j, "case.disturbances[1].expression: is empty");
}

TEST(GainFile, ShippedPaperGainsEqualModelSection5) {
  const model::GainSet g = LoadGainFile(Source("studies/gains/paper.json"));
  const model::GainSet p = model::PaperGains();
  EXPECT_EQ(g.c, p.c);
  EXPECT_EQ(g.a, p.a);
  EXPECT_EQ(g.r, p.r);
  EXPECT_EQ(g.zeta, p.zeta);
  EXPECT_EQ(g.b2, p.b2);
  EXPECT_EQ(g.b3, p.b3);
  EXPECT_EQ(g.b4, p.b4);
  EXPECT_EQ(g.eta, p.eta);
  EXPECT_DOUBLE_EQ(g.b01, 20);
  EXPECT_DOUBLE_EQ(g.b02, 0.25);
  EXPECT_DOUBLE_EQ(g.omega, 0.1);
  EXPECT_TRUE(g.Q.isIdentity(0));
  EXPECT_EQ(g.fuzzy.centres, p.fuzzy.centres);
}

TEST(GainFile, RoundTripIsBitForBit) {
  model::GainSet g = model::PaperGains();
  g.c = {1.0 / 3.0, 2.0 / 7.0, 0.1 + 0.2};
  g.Q = Eigen::Matrix3d{{2.0, 0.1, 0.0}, {0.1, 1.0 / 3.0, 0.0}, {0.0, 0.0, 5.0}};
  const nlohmann::json once = GainSetToJson(g);
  const model::GainSet back = GainSetFromJson(nlohmann::json::parse(once.dump()));
  EXPECT_EQ(back.c, g.c);
  EXPECT_EQ(back.Q, g.Q);
  EXPECT_EQ(GainSetToJson(back).dump(), once.dump());
}

TEST(GainFile, BadFilesNameTheirJsonPath) {
  nlohmann::json j = PaperGainsJson();
  j["r"][2] = "sixty";
  ExpectGainError(j, "gains.r[2]: must be a finite number");
  j = PaperGainsJson();
  j["r"] = {5, 30};
  ExpectGainError(j, "gains.r: has 2 entries, must have 3");
  j = PaperGainsJson();
  j["zeta"][0] = -1;
  ExpectGainError(j, "gains.zeta[0]: must be > 0, got -1");
  j = PaperGainsJson();
  j["gamma"] = 1;
  ExpectGainError(j, "gains.gamma: unknown key");
  j = PaperGainsJson();
  j.erase("b15");
  ExpectGainError(j, "gains.b15: is required");
  j = PaperGainsJson();
  j["Q"] = {{1, 2, 0}, {0, 1, 0}, {0, 0, 1}};
  ExpectGainError(j, "gains.Q: must be symmetric");
  j = PaperGainsJson();
  j["Q"] = {{1, 0}, {0, 1}};
  ExpectGainError(j, "gains.Q: must be \"identity\" or an 3x3 array");
  j = PaperGainsJson();
  j["fuzzy"]["width"] = 0;
  ExpectGainError(j, "gains.fuzzy.width: must be > 0");
  EXPECT_THROW(LoadGainFile("/nonexistent/gains.json"), std::invalid_argument);
}

// The gain field table drives the reader, the writer and validation: every row is written,
// required unless optional, sized n or n - 1, and refused when not positive if it must be.
TEST(GainFile, EveryFieldOfTheTableIsReadWrittenAndChecked) {
  const model::GainSet paper = model::PaperGains();
  const nlohmann::json written = GainSetToJson(paper);
  EXPECT_EQ(written.size(), model::GainFields().size() + 2);  // + Q and fuzzy
  for (const model::GainField& f : model::GainFields()) {
    SCOPED_TRACE(f.name);
    ASSERT_TRUE(written.contains(f.name));
    const int size = f.Size(3);
    if (f.vector != nullptr) {
      ASSERT_EQ(written[f.name].size(), static_cast<size_t>(size));
      EXPECT_EQ(written[f.name].get<std::vector<double>>(), paper.*(f.vector));
    } else {
      EXPECT_EQ(written[f.name].get<double>(), paper.*(f.scalar));
    }
    nlohmann::json j = PaperGainsJson();
    j.erase(f.name);
    if (f.optional) {
      EXPECT_NO_THROW(GainSetFromJson(j));
    } else {
      ExpectGainError(j, fmt::format("gains.{}: is required", f.name));
    }
    if (std::string(f.name) == "c") continue;  // c sets n: its errors are about the order
    j = PaperGainsJson();
    if (f.vector != nullptr) {
      j[f.name] = std::vector<double>(static_cast<size_t>(size + 1), 1.0);
      ExpectGainError(
          j, fmt::format("gains.{}: has {} entries, must have {}", f.name, size + 1, size));
      j[f.name] = std::vector<double>(static_cast<size_t>(size), -1.0);
      if (f.positive) {
        ExpectGainError(j, fmt::format("gains.{}[0]: must be > 0", f.name));
      } else {
        EXPECT_NO_THROW(GainSetFromJson(j));
      }
    } else {
      j[f.name] = -1.0;
      ExpectGainError(j, fmt::format("gains.{}: must be > 0", f.name));
    }
    // Validate() on the struct names the same field.
    model::GainSet g = paper;
    if (f.vector != nullptr) {
      (g.*(f.vector)).push_back(1.0);
    } else {
      g.*(f.scalar) = 0.0;
    }
    EXPECT_NE(model::Validate(g, 3).Lines().find(fmt::format("gains.{}", f.name)),
              std::string::npos);
  }
}

// Every way a file can fail to be one clean JSON document is bad input naming the file: never a
// crash (deep nesting), an internal error (1e309) or a silent choice (duplicate keys).
TEST(JsonFile, MalformedTextIsRefusedWithTheFileNamed) {
  const std::string dir = ::testing::TempDir() + "fotune_json_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  auto expect = [&](const std::string& text, const std::string& fragment) {
    const std::string file = dir + "/case.json";
    {
      std::ofstream out(file, std::ios::binary);
      out << text;
    }
    try {
      ReadJsonFile(file, "case file");
      FAIL() << "accepted " << text.substr(0, 60);
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("case file '" + file + "'"), std::string::npos) << m;
      EXPECT_NE(m.find(fragment), std::string::npos) << m;
    }
  };
  expect(std::string(100000, '[') + std::string(100000, ']'), "nested deeper than 64 levels");
  expect(R"({"a": )" + std::string(70, '[') + std::string(70, ']') + "}", "nested deeper");
  expect(R"({"alpha": 1e309})", "number overflow");
  expect(R"({"alpha": 0.9, "alpha": 0.5})", "key \"alpha\" appears twice in one object");
  expect(R"({"s": {"k": 1, "k": 2}})", "key \"k\" appears twice");
  expect(std::string("{\"a\": 1}") + '\0' + "junk", "a NUL byte at offset 8");
  expect(std::string("{\"a\": \"x") + '\0' + "y\"}", "a NUL byte at offset 8");
  expect(R"({"a": 1} {"b": 2})", "invalid JSON");
  expect("{\"a\": \"\xff\xfe\"}", "invalid JSON");
  // Nesting up to the limit and the same key in sibling objects are fine.
  {
    std::ofstream(dir + "/ok.json") << R"({"x": {"k": 1}, "y": {"k": 2}, "z": )" +
                                           std::string(60, '[') + std::string(60, ']') + "}";
  }
  EXPECT_NO_THROW(ReadJsonFile(dir + "/ok.json", "case file"));
  try {
    ReadJsonFile(dir, "case file");
    FAIL() << "accepted a directory";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// The "allowed" list of an unknown key names every key the reader accepts, optional ones too.
TEST(JsonFile, UnknownKeyErrorsListEveryAcceptedKey) {
  nlohmann::json j = PaperCaseJson();
  j["solverr"] = 1;
  try {
    CaseSpecFromJson(j);
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    for (const char* key : {"name", "description", "plant", "alpha", "x0", "disturbances",
                            "reference", "horizon_s", "step_s", "solver"}) {
      EXPECT_NE(m.find(key), std::string::npos) << key << " missing from: " << m;
    }
  }
}

}  // namespace
}  // namespace fotune::io
