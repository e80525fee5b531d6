// fotune.Gains, fotune.Case, fotune.load_gains, fotune.load_case.
#include <fmt/format.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <filesystem>

#include "python/bindings.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "util/atomic_file.h"

namespace fotune::python {

namespace {

// A Python str as UTF-8; a str that has no UTF-8 form (a lone surrogate) is refused at its path.
std::string Text(const py::handle& value, const std::string& path) {
  try {
    return value.cast<std::string>();
  } catch (const py::error_already_set& e) {
    throw std::invalid_argument(
        fmt::format("{}: not valid text (it has no UTF-8 form: a lone surrogate?)", path));
  } catch (const py::cast_error&) {
    throw std::invalid_argument(fmt::format("{}: not valid text (no UTF-8 form)", path));
  }
}

}  // namespace

namespace {

// ToJson at nesting `depth`: refused past io::kMaxJsonDepth, as input files are, before the
// recursion can exhaust the stack.
nlohmann::json ToJsonAt(const py::handle& value, const std::string& path, int depth) {
  if (depth > io::kMaxJsonDepth) {
    throw std::invalid_argument(
        fmt::format("{}: nested deeper than {} levels", path, io::kMaxJsonDepth));
  }
  if (value.is_none()) return nullptr;
  if (py::isinstance<py::bool_>(value)) return value.cast<bool>();
  if (py::isinstance<py::int_>(value)) {
    try {
      return value.cast<long long>();
    } catch (const py::cast_error&) {
      return value.cast<double>();
    }
  }
  if (py::isinstance<py::float_>(value)) return value.cast<double>();
  if (py::isinstance<py::str>(value)) return Text(value, path);
  if (py::isinstance<py::array>(value)) return ToJsonAt(value.attr("tolist")(), path, depth);
  if (py::hasattr(value, "dtype") && py::hasattr(value, "item")) {  // a numpy scalar
    return ToJsonAt(value.attr("item")(), path, depth);
  }
  if (py::isinstance<py::dict>(value)) {
    nlohmann::json object = nlohmann::json::object();
    for (const auto& [key, item] : value.cast<py::dict>()) {
      if (!py::isinstance<py::str>(key)) {
        throw std::invalid_argument(fmt::format("{}: keys must be strings", path));
      }
      const std::string name = Text(key, path);
      object[name] = ToJsonAt(item, path + "." + name, depth + 1);
    }
    return object;
  }
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    nlohmann::json array = nlohmann::json::array();
    size_t i = 0;
    for (const py::handle item : value) {
      array.push_back(ToJsonAt(item, fmt::format("{}[{}]", path, i++), depth + 1));
    }
    return array;
  }
  throw std::invalid_argument(
      fmt::format("{}: must be a number, a string, a list, a dict or a numpy array, got {}", path,
                  py::str(py::type::of(value).attr("__name__")).cast<std::string>()));
}

}  // namespace

nlohmann::json ToJson(const py::handle& value, const std::string& path) {
  return ToJsonAt(value, path, 1);
}

py::object FromJson(const nlohmann::json& json) {
  switch (json.type()) {
    case nlohmann::json::value_t::null:
      return py::none();
    case nlohmann::json::value_t::boolean:
      return py::bool_(json.get<bool>());
    case nlohmann::json::value_t::number_integer:
      return py::int_(json.get<long long>());
    case nlohmann::json::value_t::number_unsigned:
      return py::int_(json.get<unsigned long long>());
    case nlohmann::json::value_t::number_float:
      return py::float_(json.get<double>());
    case nlohmann::json::value_t::string:
      return py::str(json.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list list;
      for (const auto& item : json) list.append(FromJson(item));
      return list;
    }
    case nlohmann::json::value_t::object: {
      py::dict dict;
      for (const auto& [key, item] : json.items()) dict[py::str(key)] = FromJson(item);
      return dict;
    }
    default:
      return py::none();
  }
}

namespace {

// Arrays handed out are read-only copies: `gains.r[0] = 7` raises (numpy's "assignment
// destination is read-only") instead of changing a copy and nothing else; write the attribute.
py::array_t<double> ReadOnly(py::array_t<double> a) {
  a.attr("flags").attr("writeable") = false;
  return a;
}

py::array_t<double> Array(const std::vector<double>& values) {
  py::array_t<double> a(static_cast<py::ssize_t>(values.size()));
  std::copy(values.begin(), values.end(), a.mutable_data());
  return ReadOnly(std::move(a));
}

py::array_t<double> Matrix(const Eigen::MatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  auto view = a.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) view(i, j) = m(i, j);
  }
  return ReadOnly(std::move(a));
}

void Save(const std::string& file, const nlohmann::json& json) {
  try {
    util::WriteFileAtomically(file, json.dump(2) + "\n");
  } catch (const std::runtime_error& e) {  // a file that cannot be written: OSError, not a bug
    PyErr_SetString(PyExc_OSError, e.what());
    throw py::error_already_set();
  }
}

// The JSON `json` with `key` replaced by `value` (removed when value is None and `optional`).
nlohmann::json With(nlohmann::json json, const std::string& key, const py::handle& value,
                    const std::string& path) {
  if (value.is_none()) {
    json.erase(key);
  } else {
    json[key] = ToJson(value, path + "." + key);
  }
  return json;
}

}  // namespace

nlohmann::json Gains::Json() const {
  nlohmann::json j = io::GainSetToJson(gains);
  if (!provenance.is_null()) j["provenance"] = provenance;
  return j;
}

Gains Gains::FromJsonValue(const nlohmann::json& json) {
  Gains g;
  g.gains = io::GainSetFromJson(json);
  if (json.is_object() && json.contains("provenance")) g.provenance = json["provenance"];
  return g;
}

Case Case::FromJsonValue(nlohmann::json json, std::string default_name) {
  io::CaseSpec spec = io::CaseSpecFromJson(json, default_name);
  return Case{std::move(json), std::move(default_name), std::move(spec)};
}

namespace {

// __eq__ by `equal` against the same type; against anything else NotImplemented, so that Python
// answers False (g == 5), not TypeError.
template <class T, class Equal>
void DefEquality(py::class_<T>& cls, Equal equal) {
  cls.def("__eq__", equal);
  cls.def("__eq__", [](const T&, const py::object&) {
    return py::reinterpret_borrow<py::object>(Py_NotImplemented);
  });
}

// The case's alpha as the file writes it: a float, or the list of a multi-order plant's orders.
py::object CaseAlpha(const Case& c) {
  const std::vector<double>& orders = c.spec.plant.orders();
  if (orders.empty()) return py::float_(c.spec.alpha);
  return py::cast(orders);
}
std::string CaseAlphaText(const Case& c) {
  const std::vector<double>& orders = c.spec.plant.orders();
  return orders.empty() ? fmt::format("{}", c.spec.alpha) : nlohmann::json(orders).dump();
}

}  // namespace

void RegisterFiles(py::module_& m) {
  py::class_<Gains> gains(m, "Gains", R"(A gain set (a gain file, docs/files.md).

Every numeric gain of the file is an attribute: vectors (c, a, r, zeta, ...) read and write as
numpy arrays, scalars (b01, b02, b15, b16, omega) as floats; Q as an n x n array (write
"identity" or a matrix), fuzzy as a dict. A write is checked by the gain-file reader: a bad value
raises ValueError naming its JSON path (gains.r[2]) and leaves the set unchanged.)");
  gains.def(py::init([](const py::object& value) {
              if (py::isinstance<py::str>(value)) {
                return Gains::FromJsonValue(io::ParseJsonText(value.cast<std::string>(), "gains"));
              }
              return Gains::FromJsonValue(ToJson(value, "gains"));
            }),
            py::arg("json"), "A gain set from a gain file's JSON text or a dict of its keys.");
  gains.def_property_readonly(
      "n", [](const Gains& g) { return g.gains.order(); }, "the order n (the length of c)");
  for (const model::GainField& field : model::GainFields()) {
    const std::string name = field.name;
    gains.def_property(
        field.name,
        [field](const Gains& g) -> py::object {
          if (field.vector != nullptr) return Array(g.gains.*(field.vector));
          return py::float_(g.gains.*(field.scalar));
        },
        [name](Gains& g, const py::object& value) {
          g = Gains::FromJsonValue(With(g.Json(), name, value, "gains"));
        });
  }
  gains.def_property(
      "Q", [](const Gains& g) { return Matrix(g.gains.Q); },
      [](Gains& g, const py::object& value) {
        g = Gains::FromJsonValue(With(g.Json(), "Q", value, "gains"));
      },
      "Q of A^T P + P A = -Q (n x n); write \"identity\" or a matrix");
  gains.def_property(
      "fuzzy", [](const Gains& g) { return FromJson(io::GainSetToJson(g.gains)["fuzzy"]); },
      [](Gains& g, const py::object& value) {
        g = Gains::FromJsonValue(With(g.Json(), "fuzzy", value, "gains"));
      },
      "the fuzzy memberships: {\"centres\": [...], \"width\": w}");
  gains.def_property(
      "provenance", [](const Gains& g) { return FromJson(g.provenance); },
      [](Gains& g, const py::object& value) { g.provenance = ToJson(value, "gains.provenance"); },
      "where a tuned set came from (kept, not interpreted); None when absent");
  gains.def_static(
      "fields",
      [] {
        std::vector<std::string> names;
        for (const model::GainField& f : model::GainFields()) names.push_back(f.name);
        return names;
      },
      "the numeric gain names, in the order of gain files");
  gains.def(
      "to_json", [](const Gains& g) { return g.Json().dump(2) + "\n"; },
      "the gain file's text (reads back to the same doubles)");
  gains.def(
      "to_dict", [](const Gains& g) { return FromJson(g.Json()); }, "the gain file as a dict");
  gains.def(
      "save", [](const Gains& g, const std::string& path) { Save(path, g.Json()); },
      py::arg("path"), "writes the gain file (atomically)");
  gains.def("copy", [](const Gains& g) { return g; });
  gains.def("__copy__", [](const Gains& g) { return g; });
  gains.def("__deepcopy__", [](const Gains& g, const py::object&) { return g; });
  DefEquality(gains, [](const Gains& a, const Gains& b) { return a.Json() == b.Json(); });
  gains.def("__repr__", [](const Gains& g) {
    return fmt::format("<fotune.Gains n={} c={} r={}>", g.gains.order(),
                       nlohmann::json(g.gains.c).dump(), nlohmann::json(g.gains.r).dump());
  });

  py::class_<Case> case_(m, "Case", R"(A case (a case file, docs/files.md): plant, alpha, x(0),
disturbances, reference, horizon, step and solver.

alpha (a float, or a list for a multi-order plant), horizon_s and step_s read and write as
floats, x0 as a numpy array, name and description
as strings; plant, disturbances, reference and solver as the file's JSON values (dicts and lists;
None when absent). A write is checked by the case-file reader: a bad value raises ValueError
naming its JSON path (case.x0[1]) and leaves the case unchanged.)");
  case_.def(py::init([](const py::object& value, const std::string& name) {
              nlohmann::json json = py::isinstance<py::str>(value)
                                        ? io::ParseJsonText(value.cast<std::string>(), "case")
                                        : ToJson(value, "case");
              return Case::FromJsonValue(std::move(json), name);
            }),
            py::arg("json"), py::arg("name") = "case",
            "A case from a case file's JSON text or a dict of its keys; `name` is used when the "
            "JSON has none.");
  case_.def_property_readonly(
      "n", [](const Case& c) { return c.spec.order(); }, "the plant's order n");
  const auto scalar = [&case_](const char* key, auto get, const char* doc) {
    case_.def_property(
        key, get,
        [key = std::string(key)](Case& c, const py::object& value) {
          c = Case::FromJsonValue(With(c.json, key, value, "case"), c.default_name);
        },
        doc);
  };
  scalar(
      "name", [](const Case& c) { return c.spec.name; }, "the case's name");
  scalar(
      "description", [](const Case& c) { return c.spec.description; }, "free text");
  scalar("alpha", CaseAlpha, "the fractional order in (0, 1], or a list: one per plant state");
  scalar(
      "x0",
      [](const Case& c) {
        return Array(std::vector<double>(c.spec.x0.data(), c.spec.x0.data() + c.spec.x0.size()));
      },
      "the plant's initial state, n entries");
  scalar(
      "horizon_s", [](const Case& c) { return c.spec.solver.final_time_s; }, "T [s]");
  scalar(
      "step_s", [](const Case& c) { return c.spec.solver.step_s; }, "h [s]");
  for (const char* key : {"plant", "disturbances", "reference", "solver"}) {
    scalar(
        key,
        [key = std::string(key)](const Case& c) {
          return c.json.contains(key) ? FromJson(c.json[key]) : py::none();
        },
        "the file's value of this key (None when absent)");
  }
  case_.def(
      "to_json", [](const Case& c) { return c.json.dump(2) + "\n"; }, "the case file's text");
  case_.def(
      "to_dict", [](const Case& c) { return FromJson(c.json); }, "the case file as a dict");
  case_.def(
      "save", [](const Case& c, const std::string& path) { Save(path, c.json); }, py::arg("path"),
      "writes the case file (atomically)");
  case_.def("copy", [](const Case& c) { return c; });
  case_.def("__copy__", [](const Case& c) { return c; });
  case_.def("__deepcopy__", [](const Case& c, const py::object&) { return c; });
  DefEquality(case_, [](const Case& a, const Case& b) {
    return a.json == b.json && a.spec.name == b.spec.name;
  });
  case_.def("__repr__", [](const Case& c) {
    return fmt::format("<fotune.Case '{}' n={} alpha={} T={} h={}>", c.spec.name, c.spec.order(),
                       CaseAlphaText(c), c.spec.solver.final_time_s, c.spec.solver.step_s);
  });

  m.def(
      "load_gains",
      [](const std::string& path) {
        const nlohmann::json json = io::ReadJsonFile(path, "gain file");
        try {
          return Gains::FromJsonValue(json);
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument(fmt::format("gain file '{}': {}", path, e.what()));
        }
      },
      py::arg("path"), "Reads a gain file; errors (ValueError) name the file and the JSON path.");
  m.def(
      "load_case",
      [](const std::string& path) {
        nlohmann::json json = io::ReadJsonFile(path, "case file");
        try {
          return Case::FromJsonValue(std::move(json), std::filesystem::path(path).stem().string());
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument(fmt::format("case file '{}': {}", path, e.what()));
        }
      },
      py::arg("path"), "Reads a case file; errors (ValueError) name the file and the JSON path.");
}

}  // namespace fotune::python
