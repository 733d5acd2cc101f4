#pragma once
// Option validators whose messages say what was expected in plain words (CLI11's
// PositiveNumber and NonNegativeNumber print the range up to the largest double).

#include <CLI/CLI.hpp>

#include <cmath>
#include <string>

namespace sinew::cli {

// A number of at least `min` (> min when `strict`), checked per element of a list option.
inline CLI::Validator AtLeast(double min, bool strict) {
  const std::string what = std::string(strict ? "a number > " : "a number >= ") + CLI::detail::to_string(min);
  return CLI::Validator(
      [min, strict, what](std::string& text) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v)) return "expected " + what + ", got '" + text + "'";
        if (strict ? !(v > min) : !(v >= min)) return "expected " + what + ", got " + text;
        return "";
      },
      strict ? "POSITIVE" : "NONNEGATIVE");
}

inline const CLI::Validator kPositive = AtLeast(0, true);
inline const CLI::Validator kNonNegative = AtLeast(0, false);

}  // namespace sinew::cli
