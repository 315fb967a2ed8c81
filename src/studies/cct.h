// `ibrsim cct`: the critical clearing time by bracketing fault.<name>.duration_s over full
// simulations (SPEC.md §5). Each round probes `probes` durations on a pool of threads
// ((probes + 1)-section; two, a trisection, by default). The criterion is synchronism (SPEC.md §6)
// or a grid-code LVRT curve: from clearing on, the PCC voltage must stay above the curve (times
// from the fault start), the paper's "recovery processes meet the LVRT requirements" (Section V-C).
// The criterion is applied to the chosen converter, or to every converter of the scenario.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/text.h"
#include "io/scenario.h"

namespace ibrsim {

struct CctOptions {
  std::string engine = "rms";
  std::string fault;                      // default: the first
  std::string converter;                  // default: every converter must pass
  std::string criterion = "synchronism";  // or "lvrt-curve:NAME"
  double tol_s = 1e-4;
  double max_s = 1.0;
  // Durations probed per round ((probes + 1)-section): the result depends on this, not on the
  // thread count. Two is a trisection; more uses more cores and fewer rounds.
  int probes = 2;
  int threads = 0;  // 0: every core (at most `probes` are used)
  std::function<void(int done, int total_estimate)> progress;
  OptionNaming naming = OptionNaming::kCli;  // how errors name the options
};

struct CctResult {
  std::optional<double> cct_s;  // none when no stable or no unstable duration was found
  std::string criterion, engine, strategy;
  double lo_s = 0.0, hi_s = 0.0;  // lo passes, hi fails
  int simulations = 0;
  int probes = 2;  // per round
  // Probes whose run ended in a numerical failure (e.g. an ideal converter whose algebraic
  // equations lose their solution, the paper's "no solution, leading to a loss of
  // synchronization"): counted as failing the criterion, and reported here.
  std::vector<std::string> failed_runs;
  std::string message;  // why there is no CCT
};

// Whether one run with fault duration d passes the criterion. Throws NumericalError when the run
// fails.
bool cct_probe(const Scenario& s, const CctOptions& opt, double duration_s);

// Throws InputError, naming the option as opt.naming does, for an unknown criterion or engine
// and a tolerance, longest duration or probe count out of range.
void check_cct_options(const CctOptions& opt);

CctResult critical_clearing_time(const Scenario& s, const CctOptions& opt);

}  // namespace ibrsim
