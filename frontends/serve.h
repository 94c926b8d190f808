#pragma once
// `amortile serve`: an interactive view of a table in a browser (frontends/serve.cpp).
#include <ostream>
#include <string>
#include <vector>

namespace amortile {

std::string serve_help();
// Loads the table, listens, prints `open http://ADDRESS:PORT/` on `out` and serves until SIGINT or
// SIGTERM. Throws InputError for bad options, data or a port in use.
int run_serve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace amortile
