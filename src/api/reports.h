// The front of the library. The JSON documents the command line prints and the Python package
// returns, built in one place so that both always carry the same data.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "analysis/domain.h"
#include "core/simulation_result.h"
#include "io/scenario.h"
#include "studies/cct.h"
#include "studies/powerflow.h"

namespace ibrsim {

// summary.json: the §6 metrics, engine, steps, plus scenario, converter, strategy
// and the located events.
nlohmann::json simulation_summary(const Scenario& s, const SimulationResult& r);

// `ibrsim domain`'s stdout (without "out").
nlohmann::json domain_report(const Scenario& s, const DomainResult& r, const std::string& method);
// The boundary points inside the window, rows of (delta_deg, omega_rad_s, branch).
std::vector<std::vector<double>> domain_boundary_rows(const DomainResult& r);

// `ibrsim cct`'s stdout.
nlohmann::json cct_report(const CctResult& r);

// `ibrsim powerflow --json`: converged, iterations, the largest mismatch, buses (the case's own
// numbers, Vm, Va, type after Q-limit switching), generators, branch flows, totals, notes.
nlohmann::json powerflow_report(const PowerFlowStudy& s);
// `ibrsim powerflow`'s readable tables: a summary, buses, branches (MATPOWER's units).
std::string powerflow_text(const PowerFlowStudy& s);

// "reverse" | "grid" | "both" -> the method; throws InputError (key `option`) otherwise.
DomainMethod parse_domain_method(const std::string& name, const std::string& option = "--method");

}  // namespace ibrsim
