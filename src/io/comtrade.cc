#include "io/comtrade.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"
#include "io/output.h"

namespace ibrsim {

namespace {
// A .cfg field: no commas (the separator) and no control characters (a line break would end the
// line).
std::string clean(std::string s) {
  for (char& c : s)
    if (c == ',' || static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
  return s;
}
}  // namespace

ComtradeText comtrade_text(const ComtradeRecord& r) {
  const std::size_t n = r.t_s.size();
  for (const auto& a : r.analog)
    IBRSIM_CHECK(a.values.size() == n, "COMTRADE analog channel length");
  for (const auto& d : r.digital)
    IBRSIM_CHECK(d.values.size() == n, "COMTRADE digital channel length");
  IBRSIM_CHECK(n >= 2, "a COMTRADE record needs at least two samples");
  const double dt = (r.t_s.back() - r.t_s.front()) / static_cast<double>(n - 1);
  constexpr double kMax = 99999.0;

  std::vector<double> scale(r.analog.size());
  std::ostringstream cfg, dat;
  cfg << clean(r.station) << "," << clean(r.device) << ",1999\r\n";
  cfg << r.analog.size() + r.digital.size() << "," << r.analog.size() << "A," << r.digital.size()
      << "D\r\n";
  for (std::size_t i = 0; i < r.analog.size(); ++i) {
    const auto& a = r.analog[i];
    double peak = 0.0;
    for (double v : a.values) peak = std::max(peak, std::fabs(v));
    scale[i] = peak > 0.0 ? peak / kMax : 1.0;
    // An,ch_id,ph,ccbm,uu,a,b,skew,min,max,primary,secondary,PS
    cfg << fmt::format("{},{},{},{},{},{:.9e},0,0,-99999,99999,1,1,P\r\n", i + 1, clean(a.id),
                       clean(a.phase), clean(a.circuit), clean(a.unit), scale[i]);
  }
  for (std::size_t i = 0; i < r.digital.size(); ++i)
    cfg << fmt::format("{},{},,,0\r\n", i + 1, clean(r.digital[i].id));
  cfg << fmt::format("{:g}\r\n", r.line_frequency_hz);
  cfg << "1\r\n";
  cfg << fmt::format("{:.6f},{}\r\n", 1.0 / dt, n);
  cfg << "01/01/2026,00:00:00.000000\r\n";  // first sample: the simulation's t = 0
  cfg << "01/01/2026,00:00:00.000000\r\n";  // trigger
  cfg << "ASCII\r\n";
  cfg << "1\r\n";  // time multiplier: timestamps in µs

  for (std::size_t k = 0; k < n; ++k) {
    dat << k + 1 << "," << std::llround((r.t_s[k] - r.t_s.front()) * 1e6);
    for (std::size_t i = 0; i < r.analog.size(); ++i)
      dat << "," << std::llround(r.analog[i].values[k] / scale[i]);
    for (const auto& d : r.digital) dat << "," << (d.values[k] ? 1 : 0);
    dat << "\r\n";
  }
  return {cfg.str(), dat.str()};
}

void write_comtrade(const std::string& stem, const ComtradeRecord& record) {
  const ComtradeText text = comtrade_text(record);
  write_file_atomically(stem + ".cfg", text.cfg);
  write_file_atomically(stem + ".dat", text.dat);
}

}  // namespace ibrsim
