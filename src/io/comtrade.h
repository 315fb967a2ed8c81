// COMTRADE records (IEEE C37.111-1999, ASCII data): a .cfg and a .dat file that PSCAD,
// PowerFactory and relay test sets read. Analog values are stored as integers in
// [−99 999, 99 999] with the per-channel conversion primary = a·x + b.
#pragma once

#include <string>
#include <vector>

namespace ibrsim {

struct ComtradeAnalog {
  std::string id;              // "PCC Va"
  std::string phase;           // "A", "B", "C" or ""
  std::string circuit;         // "PCC"
  std::string unit;            // "kV", "kA"
  std::vector<double> values;  // primary values
};

struct ComtradeDigital {
  std::string id;
  std::vector<bool> values;
};

struct ComtradeRecord {
  std::string station = "ibrsim";
  std::string device = "ibrsim";
  double line_frequency_hz = 60.0;
  std::vector<double> t_s;  // sample instants (uniform)
  std::vector<ComtradeAnalog> analog;
  std::vector<ComtradeDigital> digital;
};

struct ComtradeText {
  std::string cfg, dat;
};
// The two files' contents. IBRSIM_CHECK on inconsistent channel lengths.
ComtradeText comtrade_text(const ComtradeRecord& record);

// Writes `<path_stem>.cfg` and `<path_stem>.dat` (each atomically, io/output.h). Throws
// OutputError when a file cannot be written.
void write_comtrade(const std::string& path_stem, const ComtradeRecord& record);

}  // namespace ibrsim
