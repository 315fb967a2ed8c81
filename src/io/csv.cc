#include "io/csv.h"

#include <algorithm>
#include <charconv>

#include "io/output.h"

namespace ibrsim {

namespace {

// The CSV text of the table, handed to `sink(const char*, size)` in pieces of about `chunk`
// bytes. Each number as printf's %.10g (std::to_chars, which says so): a fifth of fmt's cost for
// the same text, which was a third of a Case 1 `simulate` process (docs/PERFORMANCE.md).
template <class Sink>
bool csv_pieces(const std::vector<std::string>& header,
                const std::vector<std::vector<double>>& rows, std::size_t chunk, Sink&& sink) {
  std::string out;
  for (std::size_t i = 0; i < header.size(); ++i) (out += i ? "," : "") += header[i];
  out.push_back('\n');
  char buf[32];
  out.reserve(std::max(out.size(), chunk) + 4096);
  for (const auto& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (i) out.push_back(',');
      const auto r = std::to_chars(buf, buf + sizeof buf, row[i], std::chars_format::general, 10);
      out.append(buf, r.ptr);
    }
    out.push_back('\n');
    if (out.size() >= chunk) {
      if (!sink(out.data(), out.size())) return false;
      out.clear();
    }
  }
  return out.empty() || sink(out.data(), out.size());
}

}  // namespace

std::string csv_text(const std::vector<std::string>& header,
                     const std::vector<std::vector<double>>& rows) {
  std::string text;
  std::size_t width = 1;
  for (const auto& row : rows) width += 17 * row.size();
  text.reserve(width);
  csv_pieces(header, rows, 1 << 16, [&](const char* p, std::size_t n) {
    text.append(p, n);
    return true;
  });
  return text;
}

bool write_csv_to(std::FILE* f, const std::vector<std::string>& header,
                  const std::vector<std::vector<double>>& rows) {
  return csv_pieces(header, rows, 1 << 16,
                    [f](const char* p, std::size_t n) { return std::fwrite(p, 1, n, f) == n; });
}

void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<std::vector<double>>& rows) {
  write_file_atomically(path, [&](std::FILE* f) { return write_csv_to(f, header, rows); });
}

void write_text_file(const std::string& path, const std::string& text) {
  write_file_atomically(path, text);
}

// A value of the table's CSV: quoted when it holds a separator, a quote or a line break.
std::string csv_field(const std::string& v) {
  if (v.find_first_of(",\"\n\r") == std::string::npos) return v;
  std::string out = "\"";
  for (char c : v) {
    if (c == '"') out.push_back('"');
    out.push_back(c == '\n' || c == '\r' ? ' ' : c);
  }
  return out + "\"";
}

// The fields of one CSV line (as csv_field writes them).
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        out.back().push_back('"');
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        out.back().push_back(c);
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.emplace_back();
    } else {
      out.back().push_back(c);
    }
  }
  return out;
}

std::string join_csv(const std::vector<std::string>& fields) {
  std::string out;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (i) out += ',';
    out += csv_field(fields[i]);
  }
  return out;
}

}  // namespace ibrsim
