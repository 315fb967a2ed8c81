// Typed, located access to a TOML table. Every value a scenario needs is read through a
// TableReader, which knows the file, the line and the dotted key of every node, refuses wrong
// types and non-finite numbers, and — at finish() — any key nobody asked for, with a
// "did you mean" suggestion. Values that came from `--set` are located by their argument.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <toml++/toml.h>

#include "core/complex.h"
#include "core/error.h"

namespace ibrsim {

// What the readers share: the file name and the command-line overrides by dotted key.
struct ReadContext {
  std::string file;
  std::map<std::string, std::string>
      overrides;  // "converter.gfl.pll.ki" -> "converter.gfl.pll.ki=200"
  // Where every key read was written, by dotted key: for the checks made after reading.
  mutable std::map<std::string, InputLocation> seen;
};

// Parses a whole TOML text (a scenario or a sweep file): what toml++ cannot read safely is
// refused first (io/toml_guard.h), and a syntax error is an InputError "not valid TOML" with
// the file and line.
toml::table parse_toml_text(std::string_view text, const std::string& file_label);

class TableReader {
 public:
  TableReader(const toml::table& table, std::string path, std::shared_ptr<const ReadContext> ctx);

  const std::string& path() const { return path_; }
  bool has(std::string_view key) const;

  double number(std::string_view key);
  double number_or(std::string_view key, double default_value);
  double positive(std::string_view key);
  double positive_or(std::string_view key, double default_value);
  double non_negative_or(std::string_view key, double default_value);
  std::string string(std::string_view key);
  bool boolean_or(std::string_view key, bool default_value);
  std::string string_or(std::string_view key, std::string default_value);
  // A string that must be one of `allowed`.
  std::string choice(std::string_view key, const std::vector<std::string>& allowed,
                     std::string default_value);
  // A complex number written as [re, im].
  Complex complex(std::string_view key);
  // An array of strings (possibly empty).
  std::vector<std::string> string_array(std::string_view key);

  // A required sub-table (inline or standard).
  TableReader table(std::string_view key);
  // A sub-table whose keys all have defaults: an empty one when absent.
  TableReader table_or_empty(std::string_view key);
  bool has_table(std::string_view key) const;
  // The sub-tables of this table keyed by name, in file order: for [converter.NAME] groups.
  // Every NAME must be a plain name (core/text.h).
  std::vector<std::pair<std::string, TableReader>> named_tables();

  // Marks a key as known without reading it (read elsewhere).
  void accept(std::string_view key) { known_.emplace_back(key); }
  // Refuses every key that was not asked for.
  void finish() const;

  [[noreturn]] void fail(std::string_view key, const std::string& message) const;
  [[noreturn]] void fail_table(const std::string& message) const;
  InputLocation location_of(std::string_view key) const;

 private:
  const toml::node* get(std::string_view key) const;
  const toml::node& require(std::string_view key);
  void record(std::string_view key) const;
  std::string full_key(std::string_view key) const;
  double as_number(std::string_view key, const toml::node& node) const;

  const toml::table* table_;
  std::string path_;
  std::shared_ptr<const ReadContext> ctx_;
  std::vector<std::string> known_;
};

// A human-readable name for a TOML node's type ("a string", "an array", ...).
std::string describe_type(const toml::node& node);

}  // namespace ibrsim
