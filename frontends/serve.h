#pragma once
// `amortile serve`: an interactive view of a table in a browser (frontends/serve.cpp).
#include <chrono>
#include <ostream>
#include <string>
#include <vector>

#include "api/options.h"
#include "api/session.h"
#include "api/view.h"

namespace amortile {

enum class Encoding { Auto, Raw, Png, Jpeg };

struct ServeOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;
  int max_clients = 16;
  Encoding encoding = Encoding::Auto;
  int jpeg_quality = 85;
};

// The checked options of `amortile serve`: the server's own, the plot's job and the device.
struct ServeSetup {
  ServeOptions options;
  RenderJob job;
  std::string device;
  std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();   // before loading
};
ServeSetup parse_serve(const std::vector<std::string>& args);   // throws InputError

std::string serve_help();
// Loads the table, listens, prints `open http://ADDRESS:PORT/` on `out` and serves until SIGINT or
// SIGTERM. Throws InputError for bad options, data or a port in use.
int run_serve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
// Set on every view where set (MPI: the other ranks' frames and sorts).
struct ViewHooks {
  View::FrameHook frame;
  View::PrepareHook prepare;
};
// The same for a job whose table prepare_render has prepared in `session` (under MPI: this rank's
// share, the ranges of the whole).
int serve_prepared(const ServeSetup& setup, Session& session, PreparedJob& prepared, ViewHooks hooks,
                   std::ostream& out, std::ostream& err);

}  // namespace amortile
