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

// A batch file (`amortile batch JOBS.json`): its jobs, checked as options (relative paths made
// relative to the file's folder), and under mpirun how the ranks share them: "rows" (the default:
// every job's table is split between the ranks) or "jobs" (each rank renders whole jobs, job i on
// rank i mod N). Throws InputError naming the job.
struct BatchFile {
  std::vector<RenderJob> jobs;
  std::string split = "rows";
};
BatchFile read_batch(const std::string& path, const OptionMap& global);

// Runs the program; returns the exit code (0 ok, 1 bad input, 2 device/runtime error).
int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace amortile
