// The Python module `fotune`: cases and gain sets as objects, simulate, check, tune and
// run_study over the C++ libraries (docs/python.md).
#include <pybind11/stl.h>

#include <exception>
#include <stdexcept>

#include "python/bindings.h"
#include "sim/io/json_reader.h"
#include "sim/model/metrics.h"
#include "sim/model/simulation.h"
#include "tuning/export.h"

PYBIND11_MODULE(fotune, m) {
  namespace py = pybind11;
  m.doc() =
      "fotune: simulate, check and tune fractional-order adaptive fuzzy controllers "
      "(docs/python.md).";
  m.attr("__version__") = fotune::tuning::FotuneVersion();
  // A message quoting input bytes (a bytes argument taken as a name) raised as text: Python
  // would raise an exception without a message for one that is not UTF-8.
  py::register_exception_translator([](std::exception_ptr error) {
    try {
      if (error) std::rethrow_exception(error);
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, fotune::io::ValidUtf8(e.what()).c_str());
    } catch (const std::overflow_error& e) {  // pybind11's own mapping, kept
      PyErr_SetString(PyExc_OverflowError, fotune::io::ValidUtf8(e.what()).c_str());
    } catch (const std::range_error& e) {
      PyErr_SetString(PyExc_ValueError, fotune::io::ValidUtf8(e.what()).c_str());
    } catch (const std::runtime_error& e) {
      PyErr_SetString(PyExc_RuntimeError, fotune::io::ValidUtf8(e.what()).c_str());
    }
  });
  fotune::python::RegisterFiles(m);
  fotune::python::RegisterRuns(m);
  fotune::python::RegisterProblem(m);
  m.def("metric_names", &fotune::model::MetricNames,
        "the metrics of metrics.json and objectives, in table order");
  m.def("trace_columns", &fotune::model::TraceColumns, py::arg("n"), py::arg("applied") = false,
        "the columns of a closed-loop trace for order n (trace.csv's header); applied: with the "
        "u_applied column of a saturating actuator");
}
