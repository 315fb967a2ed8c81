// Small text utilities for user-facing messages.
#pragma once

#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace ibrsim {

// Levenshtein edit distance.
int edit_distance(std::string_view a, std::string_view b);

// The candidate closest to `word`, if it is close enough to be a plausible typo; else "".
std::string closest_match(std::string_view word, std::span<const std::string> candidates);

// "a, b, c".
std::string join(std::span<const std::string> items, std::string_view sep = ", ");

}  // namespace ibrsim
