// A served view's frames piece by piece (api/view.h, what `amortile serve` does per frame before the
// socket): View::render (the amortizer's raster and reconstruction, then the coverage read back and
// shaded) and the JPEG the moving frames are sent as. The camera pans by --pan pixels every other
// frame (moving frames, then a frame at rest); the first --warm frames are left out; medians.
//   bench_view [--data PATH] [--plot splom] [--columns day,hour,delay,distance] (scatter: the first two)
//              [--size 1920x1080] [--level 4] [--frames 80] [--warm 8] [--pan 3]
#include <chrono>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "bench/bench_util.h"

#include "api/options.h"
#include "api/session.h"
#include "api/view.h"
#include "host/image_io.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", plot = "splom", columns = "day,hour,delay,distance",
              size = "1920x1080", level = "4", frames_s = "80", warm_s = "8", pan_s = "3";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--plot", &plot}, {"--columns", &columns}, {"--size", &size},
                                         {"--level", &level}, {"--frames", &frames_s}, {"--warm", &warm_s}, {"--pan", &pan_s}}))
    return 1;
  try {
    const auto [W, H] = bench::size_of(size);
    OptionMap o = {{"data", data}, {"plot", plot}, {"margin", "0"}, {"amort", level}, {"size", size}};
    const std::vector<std::string> cols = bench::split(columns);
    if (plot == "scatter") {
      o["x"] = cols.at(0);
      o["y"] = cols.at(1);
    } else {
      o["columns"] = columns;
    }
    const RenderJob job = validate_render(o, false);
    Session session;
    std::ostringstream err;
    ProgressLine quiet{false, err, {}};
    PreparedJob prepared = prepare_render(job, session, quiet, err);
    View view(session, job, prepared.table, W, H);
    const int frames = std::stoi(frames_s), warm = std::stoi(warm_s);
    const double pan = std::stod(pan_s);
    std::vector<double> total, amortizer, raster, shading, jpeg;
    for (int f = 0; f < frames; ++f) {
      if (f % 2 == 0) view.pan(pan, 0);
      const auto t0 = Clock::now();
      const ViewFrame frame = view.render();
      const auto t1 = Clock::now();
      const std::vector<std::uint8_t> bytes = encode_jpeg(*frame.image, 80);
      const auto t2 = Clock::now();
      if (f < warm) continue;
      total.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      amortizer.push_back(frame.info.total_ms);
      raster.push_back(frame.info.render_ms);
      shading.push_back(frame.shade_ms);
      jpeg.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    }
    std::printf("device %s, %s %s %s level %s: View::render %.2f ms (amortizer %.2f, of which raster %.2f; coverage "
                "and shading %.2f), JPEG %.2f ms (medians of %zu frames)\n",
                session.rt().device_label().c_str(), data.c_str(), plot.c_str(), size.c_str(), level.c_str(),
                bench::median(total), bench::median(amortizer), bench::median(raster), bench::median(shading),
                bench::median(jpeg), total.size());
  } catch (const std::exception& e) {
    std::cerr << "bench_view: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
