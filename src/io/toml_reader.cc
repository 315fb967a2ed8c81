#include "io/toml_reader.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/text.h"
#include "io/toml_guard.h"

namespace ibrsim {

toml::table parse_toml_text(std::string_view text, const std::string& file_label) {
  check_toml_text(text, {file_label, 0, {}});
  try {
    return toml::parse(text, file_label);
  } catch (const toml::parse_error& e) {
    throw InputError({file_label, static_cast<int>(e.source().begin.line), {}}, "",
                     fmt::format("not valid TOML: {}", e.description()));
  }
}

std::string describe_type(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return fmt::format("the string \"{}\"", node.as_string()->get());
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date/time";
  }
}

TableReader::TableReader(const toml::table& table, std::string path,
                         std::shared_ptr<const ReadContext> ctx)
    : table_(&table), path_(std::move(path)), ctx_(std::move(ctx)) {}

std::string TableReader::full_key(std::string_view key) const {
  if (path_.empty()) return std::string(key);
  return path_ + "." + std::string(key);
}

InputLocation TableReader::location_of(std::string_view key) const {
  const std::string fk = key.empty() ? path_ : full_key(key);
  // A value set on the command line is located by its --set argument.
  for (const auto& [k, text] : ctx_->overrides)
    if (k == fk) return {ctx_->file, 0, text};
  const toml::node* node = key.empty() ? table_ : get(key);
  if (!node) node = table_;
  const int line = static_cast<int>(node->source().begin.line);
  // A table that only a --set created has no line: it is located by that --set argument.
  if (line == 0 && !path_.empty())
    for (const auto& [k, text] : ctx_->overrides)
      if (k.size() > path_.size() && k.compare(0, path_.size(), path_) == 0 &&
          k[path_.size()] == '.')
        return {ctx_->file, 0, text};
  return {ctx_->file, line, {}};
}

void TableReader::fail(std::string_view key, const std::string& message) const {
  throw InputError(location_of(key), full_key(key), message);
}

void TableReader::fail_table(const std::string& message) const {
  throw InputError(location_of(""), path_, message);
}

bool TableReader::has(std::string_view key) const {
  return get(key) != nullptr;
}

const toml::node* TableReader::get(std::string_view key) const {
  return table_->get(key);
}

void TableReader::record(std::string_view key) const {
  ctx_->seen[full_key(key)] = location_of(key);
}

const toml::node& TableReader::require(std::string_view key) {
  known_.emplace_back(key);
  const toml::node* node = get(key);
  if (node) record(key);
  if (!node) {
    // A misspelt required key is reported as the typo it most likely is.
    std::vector<std::string> present;
    for (auto&& [k, v] : *table_)
      if (std::find(known_.begin(), known_.end(), std::string(k.str())) == known_.end())
        present.emplace_back(k.str());
    const std::string typo = closest_match(key, present);
    if (!typo.empty())
      fail(typo, fmt::format("unknown key (did you mean '{}'?); '{}' is required", key, key));
    fail(key, "missing required key");
  }
  return *node;
}

double TableReader::as_number(std::string_view key, const toml::node& node) const {
  if (!node.is_number()) fail(key, fmt::format("expected a number, got {}", describe_type(node)));
  const double v = *node.value<double>();
  if (!std::isfinite(v)) fail(key, "expected a finite number, got " + fmt::format("{}", v));
  return v;
}

double TableReader::number(std::string_view key) {
  return as_number(key, require(key));
}

double TableReader::number_or(std::string_view key, double default_value) {
  known_.emplace_back(key);
  const toml::node* node = get(key);
  if (node) record(key);
  return node ? as_number(key, *node) : default_value;
}

double TableReader::positive(std::string_view key) {
  const double v = number(key);
  if (!(v > 0.0)) fail(key, fmt::format("expected a positive number, got {}", v));
  return v;
}

double TableReader::positive_or(std::string_view key, double default_value) {
  const double v = number_or(key, default_value);
  if (!(v > 0.0)) fail(key, fmt::format("expected a positive number, got {}", v));
  return v;
}

double TableReader::non_negative_or(std::string_view key, double default_value) {
  const double v = number_or(key, default_value);
  if (!(v >= 0.0)) fail(key, fmt::format("expected a number >= 0, got {}", v));
  return v;
}

std::string TableReader::string(std::string_view key) {
  const toml::node& node = require(key);
  if (!node.is_string()) fail(key, fmt::format("expected a string, got {}", describe_type(node)));
  return node.as_string()->get();
}

bool TableReader::boolean_or(std::string_view key, bool default_value) {
  if (!has(key)) {
    known_.emplace_back(key);
    return default_value;
  }
  const toml::node& node = require(key);
  if (!node.is_boolean())
    fail(key, fmt::format("expected true or false, got {}", describe_type(node)));
  return node.as_boolean()->get();
}

std::string TableReader::string_or(std::string_view key, std::string default_value) {
  if (!has(key)) {
    known_.emplace_back(key);
    return default_value;
  }
  return string(key);
}

std::string TableReader::choice(std::string_view key, const std::vector<std::string>& allowed,
                                std::string default_value) {
  std::string v = string_or(key, std::move(default_value));
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string hint = closest_match(v, allowed);
    fail(key, fmt::format("unknown value \"{}\"{}; expected one of: {}", v,
                          hint.empty() ? "" : fmt::format(" (did you mean \"{}\"?)", hint),
                          join(allowed)));
  }
  return v;
}

Complex TableReader::complex(std::string_view key) {
  const toml::node& node = require(key);
  const toml::array* arr = node.as_array();
  if (!arr || arr->size() != 2 || !(*arr)[0].is_number() || !(*arr)[1].is_number())
    fail(key, fmt::format("expected [re, im] (two numbers), got {}", describe_type(node)));
  const double re = *(*arr)[0].value<double>(), im = *(*arr)[1].value<double>();
  if (!std::isfinite(re) || !std::isfinite(im)) fail(key, "expected finite numbers in [re, im]");
  return {re, im};
}

std::vector<std::string> TableReader::string_array(std::string_view key) {
  const toml::node& node = require(key);
  const toml::array* arr = node.as_array();
  if (!arr) fail(key, fmt::format("expected an array of strings, got {}", describe_type(node)));
  std::vector<std::string> out;
  for (const auto& item : *arr) {
    if (!item.is_string())
      fail(key, fmt::format("expected an array of strings, found {} in it", describe_type(item)));
    out.push_back(item.as_string()->get());
  }
  return out;
}

bool TableReader::has_table(std::string_view key) const {
  const toml::node* n = get(key);
  return n && n->is_table();
}

TableReader TableReader::table(std::string_view key) {
  const toml::node& node = require(key);
  if (!node.is_table()) fail(key, fmt::format("expected a table, got {}", describe_type(node)));
  return TableReader(*node.as_table(), full_key(key), ctx_);
}

TableReader TableReader::table_or_empty(std::string_view key) {
  if (has(key)) return table(key);
  known_.emplace_back(key);
  static const toml::table empty;
  return TableReader(empty, full_key(key), ctx_);
}

std::vector<std::pair<std::string, TableReader>> TableReader::named_tables() {
  std::vector<std::pair<std::string, TableReader>> out;
  for (auto&& [k, v] : *table_) {
    const std::string name(k.str());
    known_.push_back(name);
    if (!is_plain_name(name))
      fail(name, fmt::format("expected a name of letters, digits, '_' and '-' for [{}.NAME], got "
                             "\"{}\"",
                             path_, printable(name)));
    if (!v.is_table())
      fail(name, fmt::format("expected a table [{}.{}], got {}", path_, name, describe_type(v)));
    record(name);
    out.emplace_back(name, TableReader(*v.as_table(), full_key(name), ctx_));
  }
  return out;
}

void TableReader::finish() const {
  for (auto&& [k, v] : *table_) {
    const std::string key(k.str());
    if (std::find(known_.begin(), known_.end(), key) != known_.end()) continue;
    std::vector<std::string> known_unique = known_;
    std::sort(known_unique.begin(), known_unique.end());
    known_unique.erase(std::unique(known_unique.begin(), known_unique.end()), known_unique.end());
    const std::string hint = closest_match(key, known_unique);
    fail(key, fmt::format("unknown key{}; expected one of: {}",
                          hint.empty() ? "" : fmt::format(" (did you mean '{}'?)", hint),
                          join(known_unique)));
  }
}

}  // namespace ibrsim
