#include "io/overrides.h"

#include <cctype>
#include <sstream>
#include <vector>

#include <fmt/format.h>

#include "core/text.h"
#include "io/toml_guard.h"

namespace ibrsim {

namespace {

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

bool is_key_part(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

}  // namespace

void apply_override(toml::table& root, const std::string& argument, ReadContext& ctx) {
  const InputLocation where{ctx.file, 0, argument};
  // One line, one setting: a line break would let TOML read a second key from the value that
  // is then silently dropped.
  for (char c : argument)
    if (static_cast<unsigned char>(c) < 0x20 && c != '\t')
      throw InputError(where, "",
                       "malformed --set: a control character (line break) in KEY=VALUE; give "
                       "one --set per setting");
  const auto eq = argument.find('=');
  if (eq == std::string::npos)
    throw InputError(where, "",
                     "malformed --set: expected KEY=VALUE, e.g. converter.gfl.pll.ki=200");
  const std::string key = trim(argument.substr(0, eq));
  const std::string value = trim(argument.substr(eq + 1));
  std::vector<std::string> parts;
  {
    std::stringstream ss(key);
    std::string part;
    while (std::getline(ss, part, '.')) parts.push_back(part);
    if (!key.empty() && key.back() == '.') parts.push_back("");
  }
  if (parts.empty()) throw InputError(where, "", "malformed --set: the key before '=' is empty");
  for (const auto& p : parts)
    if (!is_key_part(p))
      throw InputError(where, key,
                       "malformed --set: a key is dot-separated names of letters, digits, '_' "
                       "and '-'");
  if (value.empty()) throw InputError(where, key, "malformed --set: the value after '=' is empty");

  // Parse the value as TOML; a bare word is a string.
  toml::table parsed;
  const char c0 = value[0];
  const bool looks_like_toml = std::isdigit(static_cast<unsigned char>(c0)) || c0 == '+' ||
                               c0 == '-' || c0 == '.' || c0 == '[' || c0 == '{' || c0 == '"' ||
                               c0 == '\'' || value == "true" || value == "false" ||
                               value == "inf" || value == "nan";
  // Parsed as `v = VALUE`; what toml++ 3.3 cannot read safely is refused first (toml_guard.h).
  const std::string text = "v = " + value;
  std::string cannot_read;
  try {
    check_toml_text(text, where, false);
    parsed = toml::parse(text);
  } catch (const InputError& e) {
    cannot_read = e.message();
  } catch (const toml::parse_error& e) {
    cannot_read = std::string(e.description());
  }
  if (!cannot_read.empty()) {
    if (looks_like_toml)
      throw InputError(where, key,
                       fmt::format("malformed --set: cannot read the value '{}' ({})",
                                   printable(value), cannot_read));
    parsed = toml::table{};
    parsed.insert("v", value);
  }
  if (parsed.size() != 1 || !parsed.get("v"))
    throw InputError(
        where, key,
        fmt::format("malformed --set: the value '{}' is not one TOML value", printable(value)));

  toml::table* t = &root;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    toml::node* n = t->get(parts[i]);
    if (!n) {
      t->insert(parts[i], toml::table{});
      n = t->get(parts[i]);
    }
    if (!n->is_table()) {
      std::string prefix;
      for (std::size_t j = 0; j <= i; ++j) prefix += (j ? "." : "") + parts[j];
      throw InputError(
          where, key,
          fmt::format("malformed --set: '{}' is {}, not a table", prefix, describe_type(*n)));
    }
    t = n->as_table();
  }
  parsed.get("v")->visit([&](auto&& v) { t->insert_or_assign(parts.back(), v); });
  ctx.overrides[key] = argument;
}

}  // namespace ibrsim
