// `ibrsim sweep`: one study (simulate, cct, domain, analyze, powerflow or smallsignal) at every
// point of a parameter space, each point a set of `--set` overrides on a base scenario, run on a
// pool of threads. The result is one table, a row per point in point order, streamed to
// DIR/results.csv as the points finish (memory does not grow with the number of points); a failing
// point is a row with its status and message, never the end of the sweep. The numbers of the table
// are the same whatever the thread count or completion order (`run_time_s` is a wall time, and
// differs).
//
// A sweep file (docs/CLI.md "Sweeps"):
//   scenario = "../paper/case2.toml"   # relative to the sweep file
//   study = "cct"                       # simulate | cct | domain | analyze | powerflow
//                                       # | smallsignal
//   combine = "product"                 # or "zip" (every axis the same length)
//   set = ["converter.gfl.lvrt.strategy=decoupled"]   # fixed overrides (optional)
//   [axes]
//   "converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = 4 }            # linear
//   "branch.zc.z_pu" = [[0.1, 0.1], [0.1, 0.2]]                             # a list of values
//   "converter.gfl.pll.ki" = { from = 100.0, to = 400.0, num = 3, scale = "log" }
//   [sampling]                          # optional: random points instead of a grid
//   method = "lhs"                      # or "random"; every axis then { from, to [, scale] }
//   points = 200
//   seed = 1
//   [options]                           # the study's options (optional)
//   engine = "rms"  tol_s = 1e-4  max_s = 1.0  criterion = "synchronism"  fault = ""  ...
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "studies/cct.h"

namespace ibrsim {

struct SweepAxis {
  std::string key;                  // the dotted --set key
  std::vector<std::string> values;  // a listed axis: each level as --set value text
  long num = 0;                     // a range axis: its levels (values then empty)
  // A sampled axis (sampling.method random or lhs): the interval, linear or logarithmic.
  double from = 0.0, to = 0.0;
  bool log_scale = false;
  int line = 0, column = 0;  // where the file gives it: axes keep the file's order
};

struct SweepSpec {
  std::string file;           // the sweep file, as given
  std::string scenario_name;  // its `scenario`, as written
  std::string scenario_file;  // the base scenario, resolved against the sweep file's folder
  std::string scenario_text;  // read once
  std::string study;          // simulate | cct | domain | analyze | powerflow | smallsignal
  bool zip = false;           // axes advance together instead of as a product
  std::string sampling;       // "" (a grid), "random" or "lhs"
  long samples = 0;           // points of a sampled sweep
  std::uint64_t seed = 1;
  std::vector<SweepAxis> axes;
  std::vector<std::string> fixed_overrides;  // `set`, applied before each point's
  // Study options ([options]).
  std::string engine = "rms";
  std::string converter, fault;
  CctOptions cct;
  std::string domain_method = "reverse";
  int domain_grid_points = 201;
  std::string smallsignal_at = "pre_fault";  // smallsignal: its --at
  InputLocation options_where;               // where [options] is (its errors name it)
};

// The largest sweep: points are numbered with a long, and each is a row.
inline constexpr long kMaxSweepPoints = 100'000'000;

// Reads and checks a sweep file (InputError with file, line and key), and the base scenario
// with the first point's overrides (so that a misspelt axis key fails here, not at every row).
SweepSpec load_sweep(const std::string& path, const std::vector<std::string>& overrides = {});
// load_sweep's two halves: the sweep file's text alone (`path` names it in errors; the scenario
// is left unread: scenario_file and scenario_text empty), and the check of the first point on
// the scenario the caller has filled in. Both throw InputError. (The fuzz target `sweep`.)
SweepSpec parse_sweep(const std::string& text, const std::string& path,
                      const std::vector<std::string>& overrides = {});
void check_sweep_first_point(const SweepSpec& spec);

// What makes two runs the same sweep, for --resume: the study, the base scenario's text (as a
// hash), the fixed overrides (`set` and --set, in order), how the axes combine, the axes, the
// sampling and [options]. Stored in DIR/sweep.json as "fingerprint".
nlohmann::json sweep_fingerprint(const SweepSpec& spec);
// The parts of two fingerprints that differ, each as "NAME (the table's: X; now: Y)"; empty
// when they are the same sweep.
std::vector<std::string> fingerprint_differences(const nlohmann::json& table,
                                                 const nlohmann::json& now);

long sweep_size(const SweepSpec& spec);
// The levels of a grid axis, and level k as --set value text.
long axis_levels(const SweepAxis& axis);
std::string axis_level(const SweepAxis& axis, long k);
// The --set value text of each axis at point `index` (0-based, in point order: a product
// varies the last axis fastest).
std::vector<std::string> sweep_point_values(const SweepSpec& spec, long index);

// Which columns hold numbers (the others text): for the HDF5 copy of the table.
std::vector<bool> sweep_numeric_columns(const SweepSpec& spec);

// The table's columns: `point`, one per axis (named as its key), the study's results, `status`,
// `message`, `run_time_s`.
std::vector<std::string> sweep_columns(const SweepSpec& spec);

struct SweepRow {
  long index = 0;
  std::vector<std::string> fields;  // as sweep_columns, formatted for the CSV
  std::string status;               // ok | lost | input_error | numerical_error | internal_error
};
// Runs the study at one point. Never throws for the point's own failures: they are its status.
SweepRow run_sweep_point(const SweepSpec& spec, long index);

// A row as one string and back: how it travels between processes (fields hold no control
// characters, so a unit separator joins them).
std::string encode_sweep_row(const SweepRow& row);
SweepRow decode_sweep_row(const std::string& text);

// Other processes that compute points (MPI ranks: apps/ibrsim/mpi_sweep.cc). run_sweep's writer
// polls them besides its own threads: they take points from the same queue and window, and
// their rows join the same ordered table.
class SweepRemote {
 public:
  virtual ~SweepRemote() = default;
  virtual int workers() const = 0;
  // Without blocking: appends the rows that arrived to `rows`, and gives every idle worker the
  // point take() returns (-1: none may be taken yet, the worker stays idle; -2: none are left,
  // the worker is told to stop).
  virtual void poll(const std::function<long()>& take, std::vector<SweepRow>& rows) = 0;
  // Waits for the points still out, then tells every worker to stop.
  virtual void finish() = 0;
};

// The most threads one sweep starts (--threads above it is refused).
inline constexpr int kMaxSweepThreads = 1024;

struct SweepOptions {
  int threads = 0;      // 0: every core; 1 to kMaxSweepThreads; negative is refused
  bool resume = false;  // keep the rows of DIR/results.csv and compute only the missing points
  std::function<void(long done, long total)> progress;  // from the calling thread
  const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT): finish the running points
  // Called on the calling thread at least every 100 ms while the sweep runs (never while the
  // sweep's lock is held); true stops it as `stop` does. Python checks its signals here.
  std::function<bool()> poll;
  // Called with DIR/results.csv once the table and sweep.json are final, while the folder is
  // still locked: a caller that reads the table back reads this run's, whole.
  std::function<void(const std::string& table)> table_ready;
  SweepRemote* remote = nullptr;  // other processes computing points, if any
};

struct SweepSummary {
  long points = 0;    // in the sweep
  long computed = 0;  // by this run
  long resumed = 0;   // rows kept from an earlier run
  long written = 0;   // rows in the table now (a prefix of the points when interrupted)
  long failed = 0;    // rows of this run whose status is an error
  long lost = 0;      // rows of this run that lost synchronism
  bool interrupted = false;
  int threads = 1;          // the threads that computed points
  std::string thread_note;  // why fewer threads than asked for run (the system refused some)
  int remote_workers = 0;
};

// Runs the sweep into DIR/results.csv (the folder locked while it runs). Throws OutputError
// when the table cannot be written, InputError when --resume finds a table of another sweep
// (DIR/sweep.json's fingerprint differs, or is missing) or a kept row that this sweep cannot
// have written (a row of other points, a status outside the documented set, text in a number
// column), and for a thread count out of range. Worker threads the system refuses to start are
// done without: the sweep runs on those it obtained (on the calling thread when none).
SweepSummary run_sweep(const SweepSpec& spec, const std::string& out_dir,
                       const SweepOptions& options);

}  // namespace ibrsim
