#pragma once
// The command-line program: `amortile render|batch|compare|devices`, a thin caller of the library
// API (api/options.h: option text -> RenderJob; api/session.h: the render).
#include <ostream>
#include <string>
#include <vector>

#include "api/options.h"

namespace amortile {

// Parses the options of one command (render, batch, compare); throws InputError on an unknown
// option or a missing value.
OptionMap parse_options(const std::string& command, const std::vector<std::string>& args);

// Runs the program; returns the exit code (0 ok, 1 bad input, 2 device/runtime error).
int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace amortile
