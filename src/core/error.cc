#include "core/error.h"

#include <cstdio>
#include <cstdlib>

#include <fmt/format.h>

#include "core/text.h"

namespace ibrsim {

std::string InputLocation::to_string() const {
  // Control characters (a line break in a file name or a --set) are written as \xNN: one error,
  // one line.
  if (!override_text.empty()) return fmt::format("--set {}", printable(override_text, 4096));
  if (file.empty()) return {};
  if (line > 0) return fmt::format("{}:{}", printable(file, 4096), line);
  return printable(file, 4096);
}

namespace {
std::string compose(const InputLocation& where, const std::string& key, const std::string& msg) {
  std::string out;
  std::string loc = where.to_string();
  if (!loc.empty()) out += loc + ": ";
  if (!key.empty()) out += printable(key, 200) + ": ";
  return out + msg;
}
}  // namespace

InputError::InputError(InputLocation where, std::string key, std::string message)
    : std::runtime_error(compose(where, key, message)),
      where_(std::move(where)),
      key_(std::move(key)),
      message_(std::move(message)) {}

NumericalError::NumericalError(double time_s, std::string state, std::string message, Kind kind)
    : std::runtime_error(time_s >= 0.0
                             ? fmt::format("at t = {:.6f} s: {} ({})", time_s, message, state)
                             : fmt::format("{} ({})", message, state)),
      time_s_(time_s),
      state_(std::move(state)),
      kind_(kind) {}

void check_failed(const char* expr, const char* file, int line, const std::string& msg) {
  std::fprintf(stderr, "ibrsim internal error: %s:%d: check '%s' failed: %s\n", file, line, expr,
               msg.c_str());
  std::abort();
}

}  // namespace ibrsim
