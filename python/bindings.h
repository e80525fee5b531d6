// What the files of the Python module share: the gain-set and case objects, conversions between
// Python values and JSON, and the way a long call runs (GIL released, Ctrl-C honoured).
//
// Validation is the C++ readers' own: a field written from Python is put into the object's JSON
// form and read back through io::GainSetFromJson / io::CaseSpecFromJson, so a bad value raises
// ValueError with the same message as a bad file ("gains.r: must have 3 entries, got 2") and the
// object keeps its previous value.
#pragma once

#include <pybind11/pybind11.h>

#include <condition_variable>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <utility>

#include "sim/io/case_file.h"
#include "sim/model/gains.h"
#include "tuning/problem.h"
#include "util/cancel.h"

namespace fotune::python {

namespace py = pybind11;

// Python value -> JSON: None, bool, int, float, str, dict (str keys), list, tuple, numpy arrays
// and scalars (through tolist()/item()). Anything else raises ValueError naming `path`.
nlohmann::json ToJson(const py::handle& value, const std::string& path);
// JSON -> Python (objects as dict, arrays as list).
py::object FromJson(const nlohmann::json& json);

// A gain set (sim/io/gain_file.h) and the provenance block its file carried (kept, not read).
struct Gains {
  model::GainSet gains;
  nlohmann::json provenance;  // null when none

  // The gain file's JSON (GainSetToJson plus "provenance" when present).
  nlohmann::json Json() const;
  // Reads a gain file's JSON; `path` prefixes error messages ("gains").
  static Gains FromJsonValue(const nlohmann::json& json);
};

// A case (sim/io/case_file.h): its file's JSON, the source of truth, and the spec read from it.
struct Case {
  nlohmann::json json;
  std::string default_name;  // the name when the JSON has none (the file's stem, or "case")
  io::CaseSpec spec;

  static Case FromJsonValue(nlohmann::json json, std::string default_name);
};

void RegisterFiles(py::module_& m);    // files.cc: Gains, Case, load_gains, load_case
void RegisterRuns(py::module_& m);     // run.cc: simulate, check, tune, run_study
void RegisterProblem(py::module_& m);  // problem.cc: Problem

// An evaluation as fotune.tune returns it: {"x", "cost", "objective", "feasible", "failed",
// "failure", "parts", "metrics", "margins" ({name: value}), "rhs_evals", "batched"} and, for a
// robust objective, "scenarios", "yield", "failed_scenarios" (run.cc).
py::dict EvaluationDict(const tuning::Evaluation& e);
// The tuning problem of fotune.tune's arguments (run.cc): case and gains objects; space and
// objective file paths or dicts (objective None: ISE over [0, T]); conditions "none" or a
// condition list; constraint_mode "hard" | "penalty"; T overrides the case's horizon. Bad input
// raises ValueError naming the argument or JSON path.
tuning::TuningProblem MakeTuningProblem(const Case& c, const Gains& gains,
                                        const py::object& space_arg,
                                        const py::object& objective_arg,
                                        const std::string& conditions,
                                        const std::string& constraint_mode, double penalty_weight,
                                        const std::string& filter, std::optional<double> T);

// Runs work(cancel) on a worker thread while the calling thread waits with the GIL released,
// taking it back every 50 ms to call PyErr_CheckSignals (which must run with the GIL held, on the
// main thread, to see Ctrl-C). On a signal whose handler raised (KeyboardInterrupt), `cancel` is
// set, the worker is waited for (the libraries poll the flag: util/cancel.h) and the Python
// exception is raised. Otherwise the worker's result is returned or its exception rethrown (C++
// exceptions become Python ones by pybind11's rules: std::invalid_argument is ValueError).
// `work` must not touch Python objects.
template <class Work>
auto RunReleased(Work&& work) -> decltype(work(std::declval<const util::CancelFlag&>())) {
  using Result = decltype(work(std::declval<const util::CancelFlag&>()));
  util::CancelFlag cancel;
  std::optional<Result> result;
  std::exception_ptr error;
  std::mutex mutex;
  std::condition_variable finished;
  bool done = false;
  std::optional<py::error_already_set> interrupt;
  {
    py::gil_scoped_release release;
    std::thread worker([&] {
      try {
        result.emplace(work(cancel));
      } catch (...) {
        error = std::current_exception();
      }
      const std::lock_guard<std::mutex> lock(mutex);
      done = true;
      finished.notify_all();
    });
    std::unique_lock<std::mutex> lock(mutex);
    while (!finished.wait_for(lock, std::chrono::milliseconds(50), [&] { return done; })) {
      if (interrupt) continue;
      lock.unlock();
      {
        py::gil_scoped_acquire acquire;
        if (PyErr_CheckSignals() != 0) interrupt.emplace();  // fetches the Python error
      }
      if (interrupt) cancel.Cancel();
      lock.lock();
    }
    lock.unlock();
    worker.join();
  }
  if (interrupt) throw std::move(*interrupt);
  if (error) std::rethrow_exception(error);
  return std::move(*result);
}

}  // namespace fotune::python
