// The _ibrsim extension: the library's scenario, engines and analyses for Python. Every call
// returns the same data as the command line's JSON (api/reports.h); input errors become
// ibrsim.InputError, numerical failures ibrsim.NumericalError, with the same messages.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>

#include "analysis/analyze.h"
#include "analysis/cct.h"
#include "analysis/domain.h"
#include "analysis/simulate.h"
#include "api/reports.h"
#include "core/error.h"
#include "io/scenario.h"

namespace py = pybind11;
using namespace ibrsim;

namespace {

py::object to_python(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null:
      return py::none();
    case nlohmann::json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer:
      return py::int_(j.get<long long>());
    case nlohmann::json::value_t::number_unsigned:
      return py::int_(j.get<unsigned long long>());
    case nlohmann::json::value_t::number_float:
      return py::float_(j.get<double>());
    case nlohmann::json::value_t::string:
      return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list l;
      for (const auto& v : j) l.append(to_python(v));
      return std::move(l);
    }
    default: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = to_python(it.value());
      return std::move(d);
    }
  }
}

// A Python value as the TOML literal a --set would carry.
std::string toml_literal(const py::handle& v) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return py::str(v).cast<std::string>();
  if (py::isinstance<py::float_>(v)) return py::repr(v).cast<std::string>();
  if (py::isinstance<py::str>(v)) return nlohmann::json(v.cast<std::string>()).dump();
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    std::string out = "[";
    bool first = true;
    for (const auto& item : v) {
      out += (first ? "" : ", ") + toml_literal(item);
      first = false;
    }
    return out + "]";
  }
  throw InputError(
      {}, "",
      "set(): the value must be a number, a string, a boolean or a list of them, not " +
          py::str(py::type::of(v)).cast<std::string>());
}

// A columns-of-numpy view of a time series.
py::dict columns(const TimeSeries& ts) {
  py::dict d;
  for (std::size_t c = 0; c < ts.columns.size(); ++c) {
    py::array_t<double> a(static_cast<py::ssize_t>(ts.rows.size()));
    auto m = a.mutable_unchecked<1>();
    for (std::size_t r = 0; r < ts.rows.size(); ++r) m(static_cast<py::ssize_t>(r)) = ts.rows[r][c];
    d[py::str(ts.columns[c])] = a;
  }
  return d;
}

py::dict table(const std::vector<std::string>& names,
               const std::vector<std::vector<double>>& rows) {
  TimeSeries ts{names, rows};
  return columns(ts);
}

// The scenario as Python holds it: the file and the overrides, validated on every change.
class PyScenario {
 public:
  explicit PyScenario(std::string path) : path_(std::move(path)) { load(); }

  PyScenario& set(const std::string& key, const py::handle& value) {
    overrides_.push_back(key + "=" + toml_literal(value));
    try {
      load();
    } catch (...) {
      overrides_.pop_back();
      throw;
    }
    return *this;
  }

  Scenario load() const { return load_scenario(path_, overrides_); }
  const std::string& path() const { return path_; }
  const std::vector<std::string>& overrides() const { return overrides_; }

 private:
  std::string path_;
  std::vector<std::string> overrides_;
};

struct PyResult {
  py::dict columns;
  py::dict waveforms;  // EMT with waveforms=True: the PCC's instantaneous v_abc, i_abc
  py::dict summary;
  py::list events;
  std::string engine, converter;
};

}  // namespace

PYBIND11_MODULE(_ibrsim, m) {
  m.doc() = "ibrsim: transient voltage stability of grid-following inverter-based resources";
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<NumericalError> numerical_error(m, "NumericalError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      input_error(e.what());
    } catch (const NumericalError& e) {
      numerical_error(e.what());
    }
  });

  py::class_<PyResult>(m, "SimulationResult",
                       "The result of Scenario.simulate(): the series as numpy arrays by column "
                       "name, the summary (SPEC.md §6 metrics) and the located events.")
      .def_readonly("columns", &PyResult::columns, "dict: column name -> numpy array")
      .def_readonly("summary", &PyResult::summary, "dict: the content of summary.json")
      .def_readonly("events", &PyResult::events, "list of str: every located event")
      .def_readonly("waveforms", &PyResult::waveforms,
                    "dict: t_s, v_a_pu … i_c_pu as numpy arrays (EMT with waveforms=True; else "
                    "empty)")
      .def_readonly("engine", &PyResult::engine)
      .def_readonly("converter", &PyResult::converter)
      .def(
          "__getitem__",
          [](const PyResult& r, const std::string& k) { return r.columns[py::str(k)]; },
          "result['u_pu']: one column as a numpy array")
      .def("__repr__", [](const PyResult& r) {
        return "<ibrsim.SimulationResult " + r.engine + ", converter " + r.converter + ">";
      });

  py::class_<PyScenario>(m, "Scenario",
                         "A scenario file with overrides. Every change is validated exactly like "
                         "the file and the command line's --set.")
      .def(py::init<std::string>(), py::arg("path"))
      .def_property_readonly("path", &PyScenario::path)
      .def_property_readonly("overrides", &PyScenario::overrides,
                             "the --set arguments applied so far")
      .def_property_readonly("name", [](const PyScenario& s) { return s.load().name; })
      .def("set", &PyScenario::set, py::arg("key"), py::arg("value"),
           py::return_value_policy::reference_internal,
           "Override a value, e.g. set('converter.gfl.pll.ki', 200); returns the scenario. "
           "Raises InputError (and keeps the scenario unchanged) when the value is refused.")
      .def(
          "simulate",
          [](const PyScenario& ps, const std::string& engine, const std::string& converter,
             bool waveforms) {
            const Scenario s = ps.load();
            check_engine_name(engine, "engine");
            if (waveforms && engine != "emt")
              throw InputError({}, "waveforms", "instantaneous waveforms need engine='emt'");
            SimulateOptions o;
            o.engine = engine;
            o.converter = converter;
            o.waveforms = waveforms;
            SimulationResult r;
            {
              py::gil_scoped_release release;
              r = simulate(s, o, "engine");
            }
            PyResult out;
            out.columns = columns(r.series);
            if (waveforms) out.waveforms = columns(r.waveforms);
            out.summary = to_python(simulation_summary(s, r));
            for (const auto& e : r.events) out.events.append(e);
            out.engine = r.engine;
            out.converter = r.converter;
            return out;
          },
          py::arg("engine") = "rms", py::arg("converter") = "", py::arg("waveforms") = false,
          "Time-domain simulation (as `ibrsim simulate`), engine 'rms' or 'emt'; "
          "waveforms=True (EMT) also returns the PCC's instantaneous voltages and currents. "
          "Returns a SimulationResult.")
      .def(
          "analyze",
          [](const PyScenario& ps, const std::vector<double>& delta_deg, bool surface,
             bool phase_diagram, const std::string& converter, const std::string& fault,
             std::optional<double> phase_delta_deg) {
            AnalyzeOptions o;
            o.phase_delta_deg = phase_delta_deg;
            o.delta_degs = delta_deg;
            o.surface = surface;
            o.phase_diagram = phase_diagram;
            o.converter = converter;
            o.fault = fault;
            const AnalysisResult r = analyze(ps.load(), o);
            py::dict d = to_python(r.report);
            if (surface) d["surface"] = table(r.surface_header, r.surface_rows);
            if (phase_diagram) d["phase_diagram"] = to_python(r.phase_diagram);
            return d;
          },
          py::arg("delta_deg") = std::vector<double>{}, py::arg("surface") = false,
          py::arg("phase_diagram") = false, py::arg("converter") = "", py::arg("fault") = "",
          py::arg("phase_delta_deg") = py::none(),
          "The Section II-III analysis (as `ibrsim analyze`): a dict with the same keys as its "
          "JSON; `surface=True` adds the Fig. 3 grid as arrays, `phase_diagram=True` the Figs. 6-8 "
          "geometry (at `phase_delta_deg` when given, else at the computed clearing angle).")
      .def(
          "cct",
          [](const PyScenario& ps, const std::string& criterion, double tol_s, double max_s,
             const std::string& engine, const std::string& fault, const std::string& converter) {
            CctOptions o;
            o.criterion = criterion;
            o.tol_s = tol_s;
            o.max_s = max_s;
            o.engine = engine;
            o.fault = fault;
            o.converter = converter;
            const Scenario s = ps.load();
            CctResult r;
            {
              py::gil_scoped_release release;
              r = critical_clearing_time(s, o);
            }
            return to_python(cct_report(r));
          },
          py::arg("criterion") = "synchronism", py::arg("tol_s") = 1e-4, py::arg("max_s") = 1.0,
          py::arg("engine") = "rms", py::arg("fault") = "", py::arg("converter") = "",
          "Critical clearing time (as `ibrsim cct`): a dict with cct_s, criterion, engine, "
          "strategy, bracket_s, simulations.")
      .def(
          "domain",
          [](const PyScenario& ps, const std::string& method, double delta_half_width_deg,
             double omega_max, int grid_points, const std::string& converter) {
            DomainOptions o;
            o.method = parse_domain_method(method, "method");
            o.delta_half_width_deg = delta_half_width_deg;
            o.omega_max_rad_s = omega_max;
            o.grid_points = grid_points;
            o.converter = converter;
            const Scenario s = ps.load();
            DomainResult r;
            {
              py::gil_scoped_release release;
              r = stability_domain(s, o);
            }
            py::dict d = to_python(domain_report(s, r, method));
            if (r.area_reverse)
              d["boundary"] =
                  table({"delta_deg", "omega_rad_s", "branch"}, domain_boundary_rows(r));
            if (r.area_grid) d["grid"] = table({"delta_deg", "omega_rad_s", "stable"}, r.grid);
            return d;
          },
          py::arg("method") = "reverse", py::arg("delta_half_width_deg") = 180.0,
          py::arg("omega_max") = 60.0, py::arg("grid_points") = 201, py::arg("converter") = "",
          "Post-fault stability domain (as `ibrsim domain`): the same keys as its JSON, plus "
          "'boundary' and 'grid' as dicts of arrays.")
      .def("__repr__", [](const PyScenario& s) {
        std::ostringstream os;
        os << "<ibrsim.Scenario " << s.path() << " with " << s.overrides().size()
           << " override(s)>";
        return os.str();
      });

  m.def(
      "load", [](const std::string& path) { return PyScenario(path); }, py::arg("path"),
      "Read and validate a scenario file: ibrsim.load('cases/paper/case1.toml').");
}
