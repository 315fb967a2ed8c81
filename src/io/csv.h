// Plain CSV output: a header line and rows of numbers, full precision.
#pragma once

#include <fstream>
#include <string>
#include <vector>

namespace ibrsim {

// Opens `path` for writing, creating parent folders. Throws InputError when it cannot.
std::ofstream open_output_file(const std::string& path);

// Writes the table to `path`, creating parent folders. Throws InputError when it cannot.
void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<std::vector<double>>& rows);

// Writes `text` to `path`, creating parent folders. Throws InputError when it cannot.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace ibrsim
