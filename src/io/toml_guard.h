// A lexical check of TOML text before toml++ parses it. Debian 12's toml++ 3.3.0 turns its
// internal asserts into assumptions under NDEBUG, and a few hostile inputs break them (undefined
// behaviour in a release build; tests/fuzz/README.md lists what the fuzzing found). This check
// refuses those inputs first, with a line and a reason, and refuses nothing TOML 1.0 allows
// except the one case named below.
#pragma once

#include <string_view>

#include "core/error.h"

namespace ibrsim {

// Throws InputError at `where` (with the offending line when `lines` is true; false keeps
// `where` as it is, e.g. for a --set argument) when the text holds:
// - a character outside ASCII anywhere but in a string or a comment (never valid TOML);
// - a table header ([ or [[) whose name does not start with a bare-key character or a quote,
//   or a '.' in a header not followed by one (toml++ asserts on both);
// - a '}' closing an array or a ']' closing an inline table (toml++ asserts on `[}`);
// - a date followed by a space and a single digit (`1979-05-27 2`; toml++ asserts);
// - in a multi-line basic string, after a backslash (and the whitespace a line-ending one
//   trims), a character from U+00A1..U+0499, U+2C5E..U+3057 (not U+3000) or U+FB26..U+FEFE:
//   toml++'s whitespace test reaches an unreachable point on them. Valid TOML, the one case
//   refused that TOML allows (write the character as \uXXXX there).
void check_toml_text(std::string_view text, const InputLocation& where, bool lines = true);

}  // namespace ibrsim
