#include "io/csv.h"

#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

std::ofstream open_output_file(const std::string& path) {
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  if (ec)
    throw InputError(
        {path, 0, {}}, "",
        fmt::format("cannot create the output folder {}: {}", parent.string(), ec.message()));
  std::ofstream out(path);
  if (!out) throw InputError({path, 0, {}}, "", "cannot open the output file for writing");
  return out;
}

void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<std::vector<double>>& rows) {
  std::ofstream out = open_output_file(path);
  for (std::size_t i = 0; i < header.size(); ++i) out << (i ? "," : "") << header[i];
  out << '\n';
  for (const auto& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i)
      out << (i ? "," : "") << fmt::format("{:.10g}", row[i]);
    out << '\n';
  }
  if (!out) throw InputError({path, 0, {}}, "", "failed while writing the output file");
}

void write_text_file(const std::string& path, const std::string& text) {
  std::ofstream out = open_output_file(path);
  out << text;
  if (!out) throw InputError({path, 0, {}}, "", "failed while writing the output file");
}

}  // namespace ibrsim
