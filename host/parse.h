#pragma once
// Small value parsers shared by the command line and the environment, and the "did you mean"
// of messages about a misspelt name.
#include <cstddef>
#include <string>
#include <vector>

namespace amortile {

// A byte count: digits with an optional K, M or G (powers of 1024), e.g. 65536, 64K, 512M, 2G.
// `what` names the option or variable in the InputError (e.g. "--max-buffer").
std::size_t parse_bytes(const std::string& what, const std::string& text);

// "512 B", "64.0 KiB", "1.5 MiB", "2.0 GiB": for messages.
std::string format_bytes(std::size_t bytes);

// The optimal string alignment distance (Damerau-Levenshtein with adjacent transpositions, no
// substring edited twice) between a and b, ignoring ASCII case.
std::size_t edit_distance(const std::string& a, const std::string& b);

// The names among `known` closest to `name` when they are close: an edit distance at most
// max(1, size of name / 3) and less than the size of name, ignoring case (every name at the
// smallest such distance, at most three, in the order of `known`); empty otherwise.
std::vector<std::string> close_names(const std::string& name, const std::vector<std::string>& known);

// " (did you mean 'x'?)" / " (did you mean 'x' or 'y'?)" for close_names(name, known), each name
// written prefix + name (e.g. "--"); "" when none is close.
std::string did_you_mean(const std::string& name, const std::vector<std::string>& known, const std::string& prefix = "");

}  // namespace amortile
