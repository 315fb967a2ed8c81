// `--set key=value` overrides: applied to the parsed TOML tree before validation, so that a
// value from the command line is checked exactly like one from the file.
#pragma once

#include <string>

#include <toml++/toml.h>

#include "io/toml_reader.h"

namespace ibrsim {

// Applies one "a.b.c=value" argument to `root`. The value is parsed as a TOML value (number,
// boolean, array, inline table, quoted string); a bare word that is not TOML is taken as a
// string (`strategy=decoupled`). Missing intermediate tables are created (validation refuses
// unknown ones). Records the key in ctx.overrides. Throws InputError for a malformed argument.
void apply_override(toml::table& root, const std::string& argument, ReadContext& ctx);

}  // namespace ibrsim
