// api/view.h: a view's frames as the server sends them.
#include <gtest/gtest.h>

#include <sstream>

#include "api/options.h"
#include "api/session.h"
#include "api/view.h"
#include "raster/raster_pass.h"
#include "raster/shade.h"

namespace amortile {
namespace {

// A view reuses its coverage and image buffers from frame to frame. Through pans, a resize to a
// smaller and to a larger size and a change of shading: every frame's image is the shading of its
// coverage, shaded afresh; a frame a caller still holds keeps its pixels while later frames are
// drawn; and once the camera rests for a cycle the coverage is the native render's of that camera.
TEST(View, FramesInReusedBuffersAreTheirCoveragesShadingAndConverge) {
  Session session;
  const OptionMap options = {{"data", AMORTILE_SOURCE_DIR "/data/flights-100k.csv"}, {"plot", "splom"},
                             {"columns", "day,hour,delay,distance"}, {"size", "240x160"}, {"amort", "2"},
                             {"margin", "0"}, {"background", "#102030"}};
  const RenderJob job = validate_render(options, false);
  std::ostringstream err;
  ProgressLine quiet{false, err, {}};
  PreparedJob prepared = prepare_render(job, session, quiet, err);
  View view(session, job, prepared.table, 240, 160);
  ViewFrame held;
  RgbaImage held_copy;
  ShadeOptions shading = job.shade;
  const DeviceTable& table = session.device_table(job, table_key(job), *prepared.table, quiet);
  int converged = 0;
  for (int f = 0; f < 24; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    if (f == 6) view.resize(200, 120);
    if (f == 10) view.resize(260, 170);
    if (f == 13) {
      view.set_shading(How::Linear, "viridis");
      shading.how = How::Linear;
      shading.cmap = "viridis";
    }
    if (f < 15 && f % 3 == 1) view.pan(3, -2);
    const ViewFrame frame = view.render();
    ASSERT_TRUE(frame.image);
    const RgbaImage want = shade(view.coverage(), view.width(), view.height(), shading);
    ASSERT_EQ(frame.image->width, want.width);
    ASSERT_EQ(frame.image->height, want.height);
    ASSERT_EQ(frame.image->pixels, want.pixels);
    if (f == 3) {
      held = frame;
      held_copy = *frame.image;
    }
    if (f > 3) {
      ASSERT_EQ(held.image->pixels, held_copy.pixels) << "a held frame was drawn over";
    }
    // At rest since frame 14 with level 2 (a cycle of 4 frames): from its first converged frame on,
    // the native render of the camera.
    if (frame.converged) {
      ++converged;
      PlotSpec spec = job.spec;
      spec.width = view.width();
      spec.height = view.height();
      const SceneBuilder scenes(*prepared.table, spec);
      const std::vector<float> native = to_coverage(
          session.pass(job).render(table, scenes.build(view.camera()), native_lattice(spec.width, spec.height)));
      ASSERT_EQ(view.coverage(), native);
      std::size_t drawn = 0;
      for (float v : native) drawn += v != 0.0f;
      EXPECT_GT(drawn, 1000u);
    }
  }
  EXPECT_GE(converged, 5);

  // A view that does not shade (the Python module's) gives no image and the same coverage.
  View bare(session, job, prepared.table, 240, 160);
  bare.set_shade_frames(false);
  EXPECT_FALSE(bare.render().image);
}

// A view that rests after a zoom sorts for it in prepare(), so that the next pan's frame does not;
// the frames are those of a view that sorts in that frame itself. 1-pixel points (the SPLOM, in bins
// on a CPU, at level 1 and 3) and width-0 PCP segments.
TEST(View, PrepareAtRestSortsForTheNextPanAndChangesNoFrame) {
  Session session;
  for (const char* plot : {"splom", "pcp"})
    for (const char* amort : {"1", "3"}) {
      SCOPED_TRACE(std::string(plot) + " --amort " + amort);
      const OptionMap options = {{"data", AMORTILE_SOURCE_DIR "/data/flights-100k.csv"}, {"plot", plot},
                                 {"columns", "day,hour,delay,distance"}, {"size", "200x140"}, {"amort", amort},
                                 {"margin", "0"}};
      const RenderJob job = validate_render(options, false);
      std::ostringstream err;
      ProgressLine quiet{false, err, {}};
      PreparedJob prepared = prepare_render(job, session, quiet, err);
      View resting(session, job, prepared.table, 200, 140), plain(session, job, prepared.table, 200, 140);
      for (View* v : {&resting, &plain}) {
        v->render();   // the first frame sorts at once
        v->zoom_about(1.5, 60, 50);
        v->render();   // a new zoom: from the rows
      }
      const long before = resting.sorts();
      EXPECT_EQ(plain.sorts(), before);
      EXPECT_TRUE(resting.prepare());
      EXPECT_EQ(resting.sorts(), before + 1);
      EXPECT_FALSE(resting.prepare());   // sorted already
      for (int f = 0; f < 12; ++f) {
        SCOPED_TRACE("frame " + std::to_string(f));
        if (f % 2 == 0) {
          resting.pan(4, -3);
          plain.pan(4, -3);
        }
        const ViewFrame a = resting.render(), b = plain.render();
        ASSERT_EQ(resting.coverage(), plain.coverage());
        ASSERT_EQ(a.image->pixels, b.image->pixels);
      }
      EXPECT_EQ(resting.sorts(), before + 1);   // the pans read what prepare sorted
      EXPECT_EQ(plain.sorts(), before + 1);     // the first pan sorted
    }
}

}  // namespace
}  // namespace amortile
