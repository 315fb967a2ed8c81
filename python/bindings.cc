// The _ibrsim extension: the library's scenario, engines and analyses for Python. Every call
// returns the same data as the command line's JSON (api/reports.h); input errors become
// ibrsim.InputError, numerical failures ibrsim.NumericalError, with the same messages.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <charconv>
#include <climits>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

#include "analysis/domain.h"
#include "api/reports.h"
#include "core/error.h"
#include "io/scenario.h"
#include "studies/analyze.h"
#include "studies/cct.h"
#include "studies/comply.h"
#include "studies/domain_study.h"
#include "studies/powerflow.h"
#include "studies/simulate.h"
#include "studies/smallsignal.h"
#include "studies/sweep.h"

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
      return l;
    }
    default: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = to_python(it.value());
      return d;
    }
  }
}

// numpy's scalar types, looked up once at module init (see PYBIND11_MODULE). Deliberately never
// freed: the interpreter may already be finalised when static destructors run.
struct NumpyTypes {
  py::object generic, bool_, integer, floating, ndarray;
};
const NumpyTypes* numpy_types = nullptr;

// The deepest list/dict nesting set() accepts (TOML itself has no use for more; the limit also
// keeps the conversion's recursion bounded whatever the value).
constexpr int kMaxSetNesting = 32;

// A Python value as the TOML literal a --set would carry: booleans, 64-bit integers, floats
// (nan and ±inf included), strings, lists/tuples (arrays), dicts with str keys (inline tables),
// numpy scalars and arrays. Anything else, a cycle or a nesting beyond kMaxSetNesting is an
// InputError naming `key`; no value can crash the interpreter.
class TomlLiteral {
 public:
  explicit TomlLiteral(std::string key) : key_(std::move(key)) {}

  std::string operator()(const py::handle& v) {
    std::string out;
    write(v, 0, out);
    return out;
  }

 private:
  [[noreturn]] void refuse(const std::string& why) const {
    throw InputError({}, key_, "set(): " + why);
  }

  static std::string type_name(const py::handle& v) { return Py_TYPE(v.ptr())->tp_name; }

  // Enters a list/dict: refuses a container already being written (a cycle) or one too deep.
  void enter(const py::handle& v, int depth, const char* what) {
    for (PyObject* p : open_)
      if (p == v.ptr())
        refuse(std::string("the ") + what + " contains itself; a TOML value cannot be recursive");
    if (depth >= kMaxSetNesting)
      refuse("lists and dicts nested deeper than " + std::to_string(kMaxSetNesting) +
             " levels are not accepted");
    open_.push_back(v.ptr());
  }
  void leave() { open_.pop_back(); }

  static void write_float(double x, std::string& out) {
    if (std::isnan(x)) {
      out += "nan";
      return;
    }
    if (std::isinf(x)) {
      out += x < 0 ? "-inf" : "inf";
      return;
    }
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, x);  // shortest round-trip form
    const std::string text(buf, r.ptr);
    out += text;
    if (text.find_first_of(".e") == std::string::npos) out += ".0";  // stays a TOML float
  }

  void write_string(const py::handle& v, std::string& out) const {
    Py_ssize_t n = 0;
    const char* utf8 = PyUnicode_AsUTF8AndSize(v.ptr(), &n);
    if (!utf8) {
      PyErr_Clear();
      refuse("the string cannot be encoded as UTF-8 (it holds a lone surrogate)");
    }
    out += '"';
    for (Py_ssize_t i = 0; i < n; ++i) {
      const auto c = static_cast<unsigned char>(utf8[i]);
      if (c == '"' || c == '\\') {
        out += '\\';
        out += static_cast<char>(c);
      } else if (c == '\n') {
        out += "\\n";
      } else if (c == '\t') {
        out += "\\t";
      } else if (c < 0x20 || c == 0x7f) {  // the other control characters TOML forbids raw
        static constexpr char hex[] = "0123456789ABCDEF";
        out += "\\u00";
        out += hex[c >> 4];
        out += hex[c & 0xf];
      } else {
        out += static_cast<char>(c);  // UTF-8 as is
      }
    }
    out += '"';
  }

  void write(const py::handle& v, int depth, std::string& out) {
    PyObject* o = v.ptr();
    if (PyBool_Check(o)) {
      out += o == Py_True ? "true" : "false";
    } else if (PyLong_Check(o)) {
      int overflow = 0;
      const long long x = PyLong_AsLongLongAndOverflow(o, &overflow);
      if (overflow != 0)
        refuse("the integer does not fit in 64 bits (TOML integers are " +
               std::to_string(LLONG_MIN) + " … " + std::to_string(LLONG_MAX) + ")");
      if (x == -1 && PyErr_Occurred()) throw py::error_already_set();
      out += std::to_string(x);
    } else if (PyFloat_Check(o)) {
      write_float(PyFloat_AS_DOUBLE(o), out);
    } else if (PyUnicode_Check(o)) {
      write_string(v, out);
    } else if (PyList_Check(o) || PyTuple_Check(o)) {
      enter(v, depth, PyList_Check(o) ? "list" : "tuple");
      out += '[';
      // By index on the list's or tuple's own storage (a subclass's __iter__ is not called),
      // holding a reference to each item and rereading the size: safe if the list changes.
      const bool list = PyList_Check(o);
      for (Py_ssize_t i = 0; i < (list ? PyList_GET_SIZE(o) : PyTuple_GET_SIZE(o)); ++i) {
        const auto item = py::reinterpret_borrow<py::object>(list ? PyList_GET_ITEM(o, i)
                                                                  : PyTuple_GET_ITEM(o, i));
        if (i > 0) out += ", ";
        write(item, depth + 1, out);
      }
      out += ']';
      leave();
    } else if (PyDict_Check(o)) {
      enter(v, depth, "dict");
      const auto items = py::reinterpret_steal<py::list>(PyDict_Items(o));  // a snapshot
      if (!items) throw py::error_already_set();
      out += '{';
      bool first = true;
      for (const auto kv : items) {
        const auto pair = kv.cast<py::tuple>();
        if (!PyUnicode_Check(pair[0].ptr()))
          refuse("a dict's keys must be strings, not '" + type_name(pair[0]) + "'");
        out += first ? " " : ", ";
        first = false;
        write_string(pair[0], out);
        out += " = ";
        write(pair[1], depth + 1, out);
      }
      out += first ? "}" : " }";
      leave();
    } else if (numpy_types && py::isinstance(v, numpy_types->ndarray)) {
      // As the nested lists it holds (tolist() of a 0-d array is its scalar).
      enter(v, depth, "array");
      write(v.attr("tolist")(), depth + 1, out);
      leave();
    } else if (numpy_types &&
               (py::isinstance(v, numpy_types->bool_) || py::isinstance(v, numpy_types->integer))) {
      write(v.attr("item")(), depth, out);  // a Python bool or int
    } else if (numpy_types && py::isinstance(v, numpy_types->floating)) {
      const double x = PyFloat_AsDouble(o);  // float16 … longdouble
      if (x == -1.0 && PyErr_Occurred()) throw py::error_already_set();
      write_float(x, out);
    } else if (o == Py_None) {
      refuse("None is not a TOML value (a key cannot be unset)");
    } else if (PyBytes_Check(o) || PyByteArray_Check(o)) {
      refuse("bytes are not a TOML value; pass a str");
    } else {
      refuse("the value must be a boolean, a number, a string, or a list or dict of them, not '" +
             type_name(v) + "'");
    }
  }

  std::string key_;
  std::vector<PyObject*> open_;  // the lists/dicts being written, outermost first
};

// A columns-of-numpy view of a time series; `only` (indices): those columns alone (empty:
// every column).
py::dict columns(const TimeSeries& ts, const std::vector<std::size_t>& only = {}) {
  py::dict d;
  auto add = [&](std::size_t c) {
    py::array_t<double> a(static_cast<py::ssize_t>(ts.rows.size()));
    auto m = a.mutable_unchecked<1>();
    for (std::size_t r = 0; r < ts.rows.size(); ++r) m(static_cast<py::ssize_t>(r)) = ts.rows[r][c];
    d[py::str(ts.columns[c])] = a;
  };
  if (only.empty())
    for (std::size_t c = 0; c < ts.columns.size(); ++c) add(c);
  else
    for (std::size_t c : only) add(c);
  return d;
}

py::dict table(const std::vector<std::string>& names,
               const std::vector<std::vector<double>>& rows) {
  TimeSeries ts{names, rows};
  return columns(ts);
}

// What load_scenario() needs, copied out of a PyScenario while the GIL is held so that the load
// itself can run without it (another thread may call set() on the same object meanwhile).
struct ScenarioSource {
  std::string path;
  std::vector<std::string> overrides;
  Scenario load() const { return load_scenario(path, overrides); }
};

// Runs f() with the GIL released: the engines and analyses are pure C++ and may take seconds to
// minutes, so other Python threads (and other simulations) run meanwhile. f must not touch a
// Python object; a C++ exception leaves with the GIL reacquired.
template <class F>
auto without_gil(F&& f) -> decltype(f()) {
  py::gil_scoped_release release;
  return f();
}

// The scenario as Python holds it: the file and the overrides, validated on every change.
class PyScenario {
 public:
  explicit PyScenario(std::string path) : path_(std::move(path)) { load(); }

  PyScenario& set(const std::string& key, const py::handle& value) {
    if (key.find_first_of("=\n") != std::string::npos)
      throw InputError({}, key, "set(): the key must not contain '=' or a newline");
    overrides_.push_back(key + "=" + TomlLiteral(key)(value));
    try {
      load();
    } catch (...) {
      overrides_.pop_back();
      throw;
    }
    return *this;
  }

  Scenario load() const { return load_scenario(path_, overrides_); }
  ScenarioSource source() const { return {path_, overrides_}; }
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
  double wall_time_s = 0.0;
};

}  // namespace

PYBIND11_MODULE(_ibrsim, m) {
  m.doc() = "ibrsim: transient voltage stability of grid-following inverter-based resources";
  // Import numpy and initialise pybind11's numpy API now, once, under the import lock. Left to the
  // first py::array_t, npy_api::get() runs its function-local static initialiser (which imports
  // numpy.core.multiarray, and the import releases the GIL) inside a call: a second thread then
  // takes the GIL, blocks on the static's guard while holding it, and the first never gets the
  // GIL back to finish the import -- the first two concurrent simulate() calls deadlocked.
  const py::module_ numpy = py::module_::import("numpy");
  py::detail::npy_api::get();
  numpy_types = new NumpyTypes{numpy.attr("generic"), numpy.attr("bool_"), numpy.attr("integer"),
                               numpy.attr("floating"), numpy.attr("ndarray")};
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<NumericalError> numerical_error(m, "NumericalError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      input_error(e.what());
    } catch (const NumericalError& e) {
      numerical_error(e.what());
    } catch (const OutputError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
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
      .def_readonly("wall_time_s", &PyResult::wall_time_s,
                    "float: the engine's wall-clock time (not in summary, which is reproducible)")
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
             bool waveforms, const std::vector<std::string>& channels) {
            const ScenarioSource src = ps.source();
            struct Run {
              SimulationResult r;
              nlohmann::json summary;
            };
            const Run run = without_gil([&] {
              Scenario s = src.load();
              if (!channels.empty()) {
                s.output.channels = channels;
                s.output.option = "channels";
              }
              check_engine_name(engine, "engine");
              if (waveforms && engine != "emt")
                throw InputError({}, "waveforms", "instantaneous waveforms need engine='emt'");
              SimulateOptions o;
              o.engine = engine;
              o.converter = converter;
              o.waveforms = waveforms;
              Run out;
              out.r = simulate(s, o, "engine");
              out.summary = simulation_summary(s, out.r);
              return out;
            });
            const SimulationResult& r = run.r;
            PyResult out;
            out.columns = columns(r.series, r.written_columns);
            if (waveforms) out.waveforms = columns(r.waveforms);
            out.summary = to_python(run.summary);
            for (const auto& e : r.events) out.events.append(e);
            out.engine = r.engine;
            out.converter = r.converter;
            out.wall_time_s = r.wall_time_s;
            return out;
          },
          py::arg("engine") = "rms", py::arg("converter") = "", py::arg("waveforms") = false,
          py::arg("channels") = std::vector<std::string>{},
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
            o.naming = OptionNaming::kPython;
            const ScenarioSource src = ps.source();
            const AnalysisResult r = without_gil([&] { return analyze(src.load(), o); });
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
             const std::string& engine, const std::string& fault, const std::string& converter,
             int probes) {
            CctOptions o;
            o.probes = probes;
            o.criterion = criterion;
            o.tol_s = tol_s;
            o.max_s = max_s;
            o.engine = engine;
            o.fault = fault;
            o.converter = converter;
            o.naming = OptionNaming::kPython;
            const ScenarioSource src = ps.source();
            const nlohmann::json report =
                without_gil([&] { return cct_report(critical_clearing_time(src.load(), o)); });
            return to_python(report);
          },
          py::arg("criterion") = "synchronism", py::arg("tol_s") = 1e-4, py::arg("max_s") = 1.0,
          py::arg("engine") = "rms", py::arg("fault") = "", py::arg("converter") = "",
          py::arg("probes") = 2,
          "Critical clearing time (as `ibrsim cct`): a dict with cct_s, criterion, engine, "
          "strategy, bracket_s, simulations, probes_per_round.")
      .def(
          "_comply_report",
          [](const PyScenario& ps, const std::string& code, const std::string& converter,
             const std::string& engine, std::optional<double> scr, std::optional<double> xr,
             int threads) {
            ComplyOptions o;
            o.code = code;
            o.converter = converter;
            o.engine = engine;
            o.scr = scr;
            o.xr = xr;
            o.threads = threads;
            o.naming = OptionNaming::kPython;
            const ScenarioSource src = ps.source();
            const nlohmann::json report =
                without_gil([&] { return comply_json(comply(src.load(), o)); });
            return to_python(report);
          },
          py::arg("code"), py::arg("converter") = "", py::arg("engine") = "rms",
          py::arg("scr") = py::none(), py::arg("xr") = py::none(), py::arg("threads") = 0,
          "The grid-code battery (as `ibrsim comply --json`): a dict; Scenario.comply() returns "
          "its table as a DataFrame.")
      .def(
          "smallsignal",
          [](const PyScenario& ps, const std::string& at, const std::string& fault, int modes,
             const std::string& sigma) {
            SmallSignalOptions o;
            o.at = at;
            o.fault = fault;
            o.modes = modes;
            o.sigma = sigma;
            o.naming = OptionNaming::kPython;
            const ScenarioSource src = ps.source();
            const nlohmann::json report =
                without_gil([&] { return smallsignal_json(small_signal(src.load(), o)); });
            return to_python(report);
          },
          py::arg("at") = "pre_fault", py::arg("fault") = "", py::arg("modes") = 5,
          py::arg("sigma") = "",
          "Small-signal analysis (as `ibrsim smallsignal --json`): a dict with operating_point, "
          "equilibrium, equilibrium_note, states, eigenvalues [{re, im, frequency_hz, "
          "damping_ratio, ...}], participation (per eigenvalue, per state), least_damped (with "
          "dominant_states and mode_shape) and notes. at: 'pre_fault', 'on_fault', "
          "'post_fault' or 't=SECONDS'. sigma: a shift ('RE', 'RE+IMj', 'IMj'): the `modes` "
          "eigenvalues nearest it by shift-and-invert.")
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
            o.naming = OptionNaming::kPython;
            const ScenarioSource src = ps.source();
            struct Run {
              DomainResult r;
              nlohmann::json report;
              std::vector<std::vector<double>> boundary;
            };
            const Run run = without_gil([&] {
              const Scenario s = src.load();
              Run out;
              out.r = domain_study(s, o);
              out.report = domain_report(s, out.r, method);
              if (out.r.area_reverse) out.boundary = domain_boundary_rows(out.r);
              return out;
            });
            py::dict d = to_python(run.report);
            if (run.r.area_reverse)
              d["boundary"] = table({"delta_deg", "omega_rad_s", "branch"}, run.boundary);
            if (run.r.area_grid)
              d["grid"] = table({"delta_deg", "omega_rad_s", "stable"}, run.r.grid);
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
      "_sweep",
      [](const std::string& path, const std::string& out_dir, int threads, bool resume,
         const std::vector<std::string>& overrides) {
        if (threads < 0)
          throw InputError({}, "threads",
                           "expected 0 (every core) or more, got " + std::to_string(threads));
        // Ctrl-C: Python's handler only notes the signal; the sweep runs without the GIL, so its
        // writer loop asks here (on this thread, with the GIL taken for the call) and stops as
        // the command line does. The exception (KeyboardInterrupt, or what the program's own
        // handler raised) is raised once the running points are written.
        PyObject *err_type = nullptr, *err_value = nullptr, *err_trace = nullptr;
        std::string table_text;
        const SweepSummary r = without_gil([&] {
          const SweepSpec spec = load_sweep(path, overrides);
          SweepOptions o;
          o.threads = threads;
          o.resume = resume;
          o.poll = [&] {
            py::gil_scoped_acquire gil;
            if (PyErr_CheckSignals() == 0) return false;
            PyErr_Fetch(&err_type, &err_value, &err_trace);
            return true;
          };
          // The table as this run left it, read while the folder is still locked (after the
          // lock another sweep into the same folder may already be rewriting it).
          o.table_ready = [&](const std::string& table) {
            std::ifstream in(table, std::ios::binary);
            if (!in) throw OutputError(table, "cannot read the table back");
            std::ostringstream ss;
            ss << in.rdbuf();
            table_text = ss.str();
          };
          return run_sweep(spec, out_dir, o);
        });
        if (err_type) {
          PyErr_Restore(err_type, err_value, err_trace);
          throw py::error_already_set();
        }
        py::dict d;
        d["points"] = r.points;
        d["computed"] = r.computed;
        d["resumed"] = r.resumed;
        d["rows"] = r.written;
        d["failed"] = r.failed;
        d["lost"] = r.lost;
        d["threads"] = r.threads;
        d["thread_note"] = r.thread_note;
        d["table"] = out_dir + "/results.csv";
        d["table_text"] = py::bytes(table_text);
        return d;
      },
      py::arg("path"), py::arg("out_dir"), py::arg("threads") = 0, py::arg("resume") = false,
      py::arg("overrides") = std::vector<std::string>{},
      "Runs a sweep file into out_dir/results.csv (as `ibrsim sweep`); ibrsim.sweep() wraps it. "
      "'table_text' is the table as this run wrote it, read before the folder's lock is "
      "released.");

  m.def(
      "powerflow",
      [](const std::string& path, std::optional<bool> flat_start, std::optional<bool> q_limits,
         std::optional<double> tol, std::optional<int> max_iter,
         const std::vector<std::string>& overrides) {
        PowerFlowOverrides o{flat_start, q_limits, tol, max_iter, OptionNaming::kPython};
        const nlohmann::json report = without_gil([&] {
          const PowerFlowStudy study = power_flow_study(path, overrides, o);
          if (!study.result.converged) throw_not_converged(study);
          return powerflow_report(study);
        });
        return to_python(report);
      },
      py::arg("path"), py::arg("flat_start") = py::none(), py::arg("q_limits") = py::none(),
      py::arg("tol") = py::none(), py::arg("max_iter") = py::none(),
      py::arg("set") = std::vector<std::string>{},
      "AC power flow of a MATPOWER case file or a scenario built on one (as `ibrsim powerflow "
      "--json`): a dict with 'converged', 'iterations', 'buses' [{id, vm_pu, va_deg, ...}], "
      "'generators', 'branches', 'totals'. Options left at None are the scenario's [powerflow] "
      "(or the defaults: tol 1e-8, max_iter 30). A flow that does not converge raises "
      "NumericalError with its largest mismatch.");

  m.def(
      "load", [](const std::string& path) { return PyScenario(path); }, py::arg("path"),
      "Read and validate a scenario file: ibrsim.load('cases/paper/case1.toml').");
}
