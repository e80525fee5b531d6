// The Python module `fotune`: cases and gain sets as objects, simulate, check, tune and
// run_study over the C++ libraries (docs/python.md).
#include <pybind11/stl.h>

#include "python/bindings.h"
#include "sim/model/metrics.h"
#include "sim/model/simulation.h"
#include "tuning/export.h"

PYBIND11_MODULE(fotune, m) {
  namespace py = pybind11;
  m.doc() =
      "fotune: simulate, check and tune fractional-order adaptive fuzzy controllers "
      "(docs/python.md).";
  m.attr("__version__") = fotune::tuning::FotuneVersion();
  fotune::python::RegisterFiles(m);
  fotune::python::RegisterRuns(m);
  fotune::python::RegisterProblem(m);
  m.def("metric_names", &fotune::model::MetricNames,
        "the metrics of metrics.json and objectives, in table order");
  m.def("trace_columns", &fotune::model::TraceColumns, py::arg("n"), py::arg("applied") = false,
        "the columns of a closed-loop trace for order n (trace.csv's header); applied: with the "
        "u_applied column of a saturating actuator");
}
