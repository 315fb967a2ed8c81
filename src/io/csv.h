// Plain CSV output: a header line and rows of numbers, full precision; written atomically
// (io/output.h).
#pragma once

#include <string>
#include <vector>

namespace ibrsim {

// The table as CSV text.
std::string csv_text(const std::vector<std::string>& header,
                     const std::vector<std::vector<double>>& rows);

// Writes the table to `path`, creating parent folders. Throws OutputError when it cannot.
void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<std::vector<double>>& rows);

// Writes `text` to `path`, creating parent folders. Throws OutputError when it cannot.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace ibrsim
