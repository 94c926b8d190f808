#pragma once
// The command-line program: `amortile render|batch|devices`. Options are parsed into a flat
// name -> value map first, so a batch job (a JSON object) and a command line share one meaning.
#include <map>
#include <ostream>
#include <string>
#include <vector>

namespace amortile {

using OptionMap = std::map<std::string, std::string>;

// Parses `--name value` / `--flag` pairs of one command; throws InputError on an unknown option or a
// missing value. `command` names the command in messages.
OptionMap parse_options(const std::string& command, const std::vector<std::string>& args);

// Runs the program; returns the exit code (0 ok, 1 bad input, 2 device/runtime error).
int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace amortile
