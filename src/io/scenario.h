// The scenario: a network with devices, faults and simulation settings, read from a TOML file
// (with `--set` overrides) and validated in one place. The key names are the public interface
// (docs/SCENARIOS.md); they are extended, never renamed.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.h"
#include "core/per_unit.h"
#include "devices/fault.h"
#include "devices/gfl_converter/gfl_control.h"
#include "devices/induction_motor/induction_motor_model.h"
#include "devices/sync_machine/sync_machine_model.h"
#include "network/network.h"
#include "network/powerflow.h"

namespace ibrsim {

struct SimulationParams {
  double t_end_s = 1.0;
  double output_step_s = 1e-3;  // one output row per step
  double max_step_s = 0.01;     // RMS engine: largest internal step
  double step_s = 20e-6;        // EMT engine: fixed step
  double rtol = 1e-6;           // RMS engine: relative tolerance (docs/PERFORMANCE.md)
  double atol = 1e-6;           // RMS engine: absolute tolerance
  long max_steps = 0;           // RMS engine: step budget (0: from t_end_s and max_step_s)
  // RMS engine: the network's formulation (rms/network_rows.h): "ports" (Kron-reduced, dense),
  // "buses" (every bus, sparse), or "auto" (buses above kAutoBusesThreshold buses).
  std::string rms_network = "auto";
};

// `[output]`: the channels a run records (glob patterns over the column names, `*` and `?`;
// sim/outputs.h). Empty: the default set.
struct OutputParams {
  std::vector<std::string> channels;
  std::string option;  // "--channels" when the command line set them ("": the file)
};

// Inner-dynamics values used when a converter has no `dynamics` table: typical published
// values (WECC REGC_A/REEC_A defaults T_rv = 0.02 s, T_g = 0.02 s; no transport delay).
inline constexpr ConverterDynamics kDefaultDynamics{0.02, 0.02, 0.0};

// `[network.motor_load]` of a scenario built on a MATPOWER case: a share of the active power of
// every load of the case is drawn by an induction motor ("m<bus>") of the given loading
// (P / S_m), the rest of the load by an impedance (sim/power_flow_init.h).
struct MotorLoadShare {
  double share = 0.5;       // of each load's P
  double loading_pu = 0.5;  // P_motor / S_m: sets each motor's rating
  InductionMotorParams
      motor;  // the circuit, model, inertia and torque law (bus, s_mva, p_mw unset)
};

struct Scenario {
  std::string name;  // the file's stem, used for default output folders
  std::string file;  // the path it was read from
  std::string title;
  SystemBase base;
  Network network;
  std::vector<GflConverterParams> converters;
  std::vector<InductionMotorParams> motors;
  std::vector<MachineUnitParams> machines;
  std::vector<FaultParams> faults;
  SimulationParams simulation;
  OutputParams output;
  // A scenario built on a MATPOWER case (`[network] matpower`): the case with the scenario's
  // edits, and the `[powerflow]` options. Its power flow is `ibrsim powerflow SCENARIO`. Its
  // `network` holds the case's buses, branches and fixed shunts; the loads (impedances and
  // motors) and the machines' dispatch come from the power flow when a dynamic run is
  // initialised (sim/power_flow_init.h), which sets `initialized`.
  std::optional<PowerSystemCase> power_system;
  PowerFlowOptions powerflow;
  std::optional<MotorLoadShare> motor_load;
  bool initialized = false;
  // The solved bus voltages of that power flow (by bus): where the devices' steady state starts.
  std::vector<Complex> bus_voltage_start;
  // Where each key read was written (file:line or its --set argument), by dotted key.
  std::shared_ptr<const std::map<std::string, InputLocation>> locations;

  // Where `key` ("simulation.step_s") was written; for a key left at its default, where its
  // nearest enclosing table was; else the file alone. For checks made after reading.
  InputLocation where(const std::string& key) const;

  // By name; nullptr when absent.
  const GflConverterParams* find_converter(std::string_view wanted) const;
  // The converter a command works on: the named one, or the first when `wanted` is empty.
  // Throws InputError (key `option`) when there is none or the name is unknown.
  const GflConverterParams& select_converter(const std::string& wanted,
                                             const std::string& option = "--converter") const;
  const FaultParams* find_fault(std::string_view wanted) const;
  // Throws InputError when `what` (a dynamic study: "simulate", "analyze", ...) cannot run on
  // this scenario built on a MATPOWER case: a generator in service without a [machine] table.
  void require_dynamic(std::string_view what) const;
  // The network after `f` has cleared: without the branches it trips.
  Network network_after(const FaultParams& f) const {
    return without_branches(network, f.trip_branches);
  }
};

// "branch a" / "branches a, b": what the fault's protection opens.
std::string tripped_branches_text(const Scenario& s, const FaultParams& f);
// The event log's words for a fault's application or clearing: "fault f1 applied",
// "fault f1 cleared, branch l2 opened" (every engine logs the same).
std::string fault_event_text(const Scenario& s, const FaultParams& f, bool applied);

// The largest scenario read (16 MiB): a 2 383-bus network is about 1 MiB of TOML.
inline constexpr std::size_t kMaxScenarioBytes = std::size_t{16} << 20;

// Reads and validates a scenario file, applying `overrides` ("key=value") first. Throws
// InputError naming the file, line and key for anything it refuses.
Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides = {});
// The text of an input file (`what`: "scenario file", "sweep file"), at most kMaxScenarioBytes.
// Throws InputError naming the path when it is a folder, unreadable or larger.
std::string read_input_file(const std::string& path, const std::string& what);

// The same from TOML text; `file_label` stands for the file name in messages.
Scenario parse_scenario(std::string_view toml_text, const std::string& file_label,
                        const std::vector<std::string>& overrides = {});

}  // namespace ibrsim
