#include "io/csv.h"

#include <fmt/format.h>

#include "io/output.h"

namespace ibrsim {

std::string csv_text(const std::vector<std::string>& header,
                     const std::vector<std::vector<double>>& rows) {
  fmt::memory_buffer out;
  for (std::size_t i = 0; i < header.size(); ++i)
    fmt::format_to(std::back_inserter(out), "{}{}", i ? "," : "", header[i]);
  out.push_back('\n');
  for (const auto& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i)
      fmt::format_to(std::back_inserter(out), "{}{:.10g}", i ? "," : "", row[i]);
    out.push_back('\n');
  }
  return fmt::to_string(out);
}

void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<std::vector<double>>& rows) {
  write_file_atomically(path, csv_text(header, rows));
}

void write_text_file(const std::string& path, const std::string& text) {
  write_file_atomically(path, text);
}

}  // namespace ibrsim
