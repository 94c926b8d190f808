#pragma once
// Small value parsers shared by the command line and the environment.
#include <cstddef>
#include <string>

namespace amortile {

// A byte count: digits with an optional K, M or G (powers of 1024), e.g. 65536, 64K, 512M, 2G.
// `what` names the option or variable in the InputError (e.g. "--max-buffer").
std::size_t parse_bytes(const std::string& what, const std::string& text);

// "512 B", "64.0 KiB", "1.5 MiB", "2.0 GiB": for messages.
std::string format_bytes(std::size_t bytes);

}  // namespace amortile
