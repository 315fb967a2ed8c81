// The ibrsim command-line program: parses arguments, calls the library, prints results.
// Exit codes: 0 success (loss of synchronism included), 2 bad input, 3 numerical failure.
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "analysis/analyze.h"
#include "core/error.h"
#include "io/csv.h"
#include "io/scenario.h"

namespace {

using namespace ibrsim;

struct CommonArgs {
  std::string scenario;
  std::vector<std::string> overrides;
};

void add_common(CLI::App* cmd, CommonArgs& a) {
  cmd->add_option("scenario", a.scenario, "Scenario file (TOML)")->required();
  cmd->add_option("--set", a.overrides,
                  "Override a scenario value, KEY=VALUE (e.g. converter.gfl.pll.ki=200); "
                  "repeatable")
      ->type_name("KEY=VALUE");
}

int run_analyze(const CommonArgs& common, const AnalyzeOptions& opt, const std::string& surface,
                const std::string& phase) {
  const Scenario s = load_scenario(common.scenario, common.overrides);
  AnalyzeOptions o = opt;
  o.surface = !surface.empty();
  o.phase_diagram = !phase.empty();
  const AnalysisResult r = analyze(s, o);
  if (o.surface) write_csv(surface, r.surface_header, r.surface_rows);
  if (o.phase_diagram) {
    if (r.phase_diagram.is_null())
      throw InputError({}, "--phase-diagram",
                       "no phase diagram: it needs a fault and a post-fault equilibrium at the "
                       "clearing angle (see \"notes\" in the output)");
    write_text_file(phase, r.phase_diagram.dump(2) + "\n");
  }
  std::cout << r.report.dump(2) << std::endl;
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "ibrsim: transient voltage stability of grid-following inverter-based resources\n"
      "(PLL-synchronised converters with LVRT control, phasor and EMT simulation)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("ibrsim 0.1.0"));

  CommonArgs analyze_args;
  AnalyzeOptions analyze_opt;
  std::string surface_path, phase_path;
  CLI::App* analyze_cmd = app.add_subcommand(
      "analyze",
      "Section II-III analysis: Thevenin equivalents, operating point, fault class, "
      "delta trend, equilibria, critical angles and the Table I tendency (JSON)");
  add_common(analyze_cmd, analyze_args);
  analyze_cmd->add_option("--converter", analyze_opt.converter, "Converter name (default: first)");
  analyze_cmd->add_option("--fault", analyze_opt.fault, "Fault name (default: first)");
  analyze_cmd->add_option("--delta-deg", analyze_opt.delta_degs,
                          "PLL angle at which to list post-fault equilibria; repeatable");
  analyze_cmd->add_option("--surface", surface_path,
                          "Write the Fig. 3 power-injection surface to this CSV file");
  analyze_cmd->add_option("--phase-diagram", phase_path,
                          "Write the Figs. 6-8 phase-diagram geometry to this JSON file");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitInputError;
  }

  try {
    if (analyze_cmd->parsed())
      return run_analyze(analyze_args, analyze_opt, surface_path, phase_path);
  } catch (const InputError& e) {
    std::cerr << "ibrsim: error: " << e.what() << std::endl;
    return kExitInputError;
  } catch (const NumericalError& e) {
    std::cerr << "ibrsim: numerical failure: " << e.what() << std::endl;
    return kExitNumericalError;
  } catch (const std::exception& e) {
    std::cerr << "ibrsim: internal error: " << e.what() << std::endl;
    return 1;
  }
  return kExitOk;
}
