// A table of samples: named columns, one row per output instant. Engines write it; metrics,
// CSV writers and bindings read it.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace ibrsim {

struct TimeSeries {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;

  // Index of a column; throws std::out_of_range when absent.
  std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < columns.size(); ++i)
      if (columns[i] == name) return i;
    throw std::out_of_range("no column " + name);
  }
  bool has(const std::string& name) const {
    for (const auto& c : columns)
      if (c == name) return true;
    return false;
  }
  std::vector<double> column(const std::string& name) const {
    const std::size_t i = col(name);
    std::vector<double> out;
    out.reserve(rows.size());
    for (const auto& r : rows) out.push_back(r[i]);
    return out;
  }
};

}  // namespace ibrsim
