// `amortile serve`: one static page and one WebSocket per view (frontends/web/PROTOCOL.md), on
// Boost.Beast. Three kinds of thread, each knowing only its part:
//   * the network thread (one io_context) accepts, reads camera messages into each client's
//     pending state and writes frames, latest first: a frame waiting to be written is replaced by a
//     newer one, never queued behind it;
//   * the render thread owns every View (api/view.h) and the device: round robin over the clients,
//     it applies each client's pending messages as one camera step and renders a frame for a client
//     with fewer than kInFlight unacknowledged frames whose view needs one; a slow client gets fewer
//     frames and never holds up another;
//   * the main thread waits for SIGINT / SIGTERM.
#include "frontends/serve.h"

#include <malloc.h>
#include <signal.h>

// Boost 1.74's asio/awaitable.hpp uses std::exchange without including <utility> (C++20, GCC 12).
#include <utility>

#include <atomic>
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <unistd.h>

#include "api/session.h"
#include "api/view.h"
#include "host/error.h"
#include "host/image_io.h"
#include "raster/shade.h"

namespace amortile {

const std::map<std::string, std::string>& embedded_web();

namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

constexpr int kInFlight = 2;                     // frames sent and not yet acknowledged, per client
constexpr std::size_t kMaxMessage = 64 * 1024;   // bytes of one message from a page
constexpr int kMaxSide = 4096;                   // pixels of a view's width or height
// --encoding auto: how long the camera must rest after a frame sent lossy (JPEG) though exact before
// its lossless still (PNG) is sent. Encoding a 1920x1080 PNG takes ~60 ms on one core here; sent at
// once it held up the next camera message's frame by that much at every step of a drag (serve_bench:
// level 1 gave 15 frames/s, half of them stills nobody saw).
constexpr auto kStillRest = std::chrono::milliseconds(120);

const std::vector<OptionSpec>& serve_only_options() {
  static const std::vector<OptionSpec> specs = {
      {"bind", "ADDRESS", "address to listen on (default 127.0.0.1: this machine only)"},
      {"port", "N", "port (default 8080; 0 picks a free one and prints it)"},
      {"max-clients", "N", "views served at once (default 16); more are refused with a message"},
      {"encoding", "auto|raw|png|jpeg", "frames: auto (JPEG while refining, PNG once exact), or one for all"},
      {"jpeg-quality", "Q", "JPEG quality of moving frames, 1..100 (default 85)"},
  };
  return specs;
}

// The server's own options and those of `amortile render` that describe the plot (no outputs).
std::vector<OptionSpec> serve_options() {
  std::vector<OptionSpec> all;
  const std::set<std::string> skip = {"out", "aggregate", "summary", "frames", "frame-out", "camera-path", "log", "timings", "size"};
  for (auto& s : render_options())
    if (!skip.count(s.name)) all.push_back(s);
  for (auto& s : serve_only_options()) all.push_back(s);
  return all;
}

// ---- one client ------------------------------------------------------------------------------

// What the page sent since the render thread last looked, merged: camera operations in order (the
// view applies them all before its next frame: latest camera wins), the newest size, level and
// shading.
struct Pending {
  bool hello = false, resize = false;
  int w = 0, h = 0;
  struct CameraOp { char kind; double a, b, c; };   // 'p' pan (dx, dy), 'z' zoom (f, x, y), 'r' reset
  std::vector<CameraOp> ops;
  std::uint32_t last_id = 0;
  std::optional<nlohmann::json> level, shade;
  std::vector<std::string> errors;   // refused messages, answered in order
};

struct Server;

std::shared_ptr<std::string> error_message(const std::string& text) {
  return std::make_shared<std::string>(nlohmann::json({{"t", "error"}, {"message", text}}).dump());
}

class Client : public std::enable_shared_from_this<Client> {
 public:
  Client(Server& server, websocket::stream<beast::tcp_stream> ws) : server_(server), ws_(std::move(ws)) {}

  // Network thread: the upgrade; a client over the limit gets its message and is closed.
  void start(http::request<http::string_body> req, const std::string& refuse);
  // Network thread: queue a message. A frame replaces a frame that is still waiting (that one is
  // counted as acknowledged: it will never be drawn); text is kept in order.
  void send(std::shared_ptr<std::string> bytes, bool binary);
  // Network thread: the last message, then the close; nothing is sent after it.
  void close_with(const std::string& why);

  std::mutex mutex;               // guards pending
  Pending pending;
  std::atomic<int> in_flight{0};
  std::atomic<bool> closed{false};
  std::atomic<bool> closing{false};   // closed after its last message: no more frames
  std::unique_ptr<View> view;     // render thread only
  std::uint32_t seq = 0;          // render thread only
  std::uint32_t applied_id = 0;   // render thread only
  bool still_owed = false;        // render thread only: a lossless still is owed at still_at
  bool sort_owed = false;         // render thread only: View::prepare is owed at still_at
  Clock::time_point still_at{};   // render thread only: when the camera will have rested

 private:
  Server& server_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  struct Out { std::shared_ptr<std::string> bytes; bool binary; };
  std::deque<Out> queue_;
  bool writing_ = false, close_after_ = false;
  std::uint32_t acked_ = 0;   // the newest frame the client acknowledged
  void read();
  // Parses one message into `pending`; false: malformed, the client is answered and closed.
  bool on_message(const std::string& text);
  void write_next();
  void finish();
};

// ---- the server ------------------------------------------------------------------------------

struct Server {
  ServeOptions options;
  RenderJob job;
  Session& session;
  std::shared_ptr<Table> table;
  ViewHooks hooks;   // set on every view (MPI: the other ranks' frames and sorts)
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::mutex mutex;   // guards clients and work
  std::vector<std::shared_ptr<Client>> clients;
  std::condition_variable wake;
  bool work = false;
  std::atomic<bool> stopping{false};
  std::ostream& err;

  Server(Session& s, std::ostream& e) : session(s), err(e) {}

  void notify() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      work = true;
    }
    wake.notify_one();
  }

  void accept() {
    acceptor.async_accept(ioc, [this](beast::error_code ec, tcp::socket socket) {
      if (stopping) return;
      if (!ec) {
        // Nagle's algorithm holds a small write back while earlier bytes are unacknowledged, and the
        // client delays its ACK (~40 ms): every small frame (a sparse or zoomed-in view) would wait.
        beast::error_code ignored;
        socket.set_option(tcp::no_delay(true), ignored);
        handle_http(std::make_shared<beast::tcp_stream>(std::move(socket)));
      }
      accept();
    });
  }

  // One HTTP request: the page, the WebSocket upgrade, or 404. Nothing else is served.
  void handle_http(std::shared_ptr<beast::tcp_stream> stream) {
    auto buffer = std::make_shared<beast::flat_buffer>();
    auto parser = std::make_shared<http::request_parser<http::string_body>>();
    parser->body_limit(kMaxMessage);
    parser->header_limit(16 * 1024);
    stream->expires_after(std::chrono::seconds(30));
    http::async_read(*stream, *buffer, *parser, [this, stream, buffer, parser](beast::error_code ec, std::size_t) {
      if (ec) return;   // no request, or a malformed one: the connection is dropped
      http::request<http::string_body> req = parser->release();
      const std::string target(req.target());
      if (websocket::is_upgrade(req) && target == "/ws") {
        stream->expires_never();
        auto c = std::make_shared<Client>(*this, websocket::stream<beast::tcp_stream>(std::move(*stream)));
        std::string refuse;
        {
          std::lock_guard<std::mutex> lock(mutex);
          if ((int)clients.size() >= options.max_clients)
            refuse = "the server serves " + std::to_string(options.max_clients) +
                     " views at once (--max-clients); close another tab and reload";
          else
            clients.push_back(c);
        }
        c->start(std::move(req), refuse);
        return;
      }
      auto res = std::make_shared<http::response<http::string_body>>();
      res->version(req.version());
      res->keep_alive(false);
      res->set(http::field::server, "amortile");
      res->set(http::field::cache_control, "no-store");
      const auto page = embedded_web().find("index.html");
      if (req.method() == http::verb::get && target == "/" && page != embedded_web().end()) {
        res->result(http::status::ok);
        res->set(http::field::content_type, "text/html; charset=utf-8");
        res->body() = page->second;
      } else {
        res->result(http::status::not_found);
        res->set(http::field::content_type, "text/plain; charset=utf-8");
        res->body() = "not found: this server serves / and /ws only\n";
      }
      res->prepare_payload();
      http::async_write(*stream, *res, [stream, res](beast::error_code, std::size_t) {
        beast::error_code ignore;
        stream->socket().shutdown(tcp::socket::shutdown_send, ignore);
      });
    });
  }

  void post(const std::shared_ptr<Client>& c, std::shared_ptr<std::string> bytes, bool binary) {
    net::post(ioc, [c, bytes, binary] { c->send(bytes, binary); });
  }

  bool serve_client(const std::shared_ptr<Client>& c);
  void render_loop();
  std::shared_ptr<std::string> scene_message(const View& v) const;
  std::shared_ptr<std::string> frame_message(Client& c, const ViewFrame& f);
};

void Client::start(http::request<http::string_body> req, const std::string& refuse) {
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.read_message_max(kMaxMessage);
  auto self = shared_from_this();
  auto r = std::make_shared<http::request<http::string_body>>(std::move(req));
  ws_.async_accept(*r, [self, r, refuse](beast::error_code ec) {
    if (ec) return self->finish();
    if (!refuse.empty()) return self->close_with(refuse);
    self->read();
  });
}

void Client::read() {
  auto self = shared_from_this();
  ws_.async_read(buffer_, [self](beast::error_code ec, std::size_t) {
    if (ec) return self->finish();   // closed, vanished, or a message over kMaxMessage (closed by Beast: 1009)
    const bool text = self->ws_.got_text();
    std::string msg = beast::buffers_to_string(self->buffer_.data());
    self->buffer_.consume(self->buffer_.size());
    const bool ok = text ? self->on_message(msg) : false;
    if (!text) self->close_with("binary messages are not part of the protocol; closing");
    if (ok) self->read();
  });
}

static bool finite_number(const nlohmann::json& j, const char* key, double& out) {
  if (!j.contains(key) || !j[key].is_number()) return false;
  out = j[key].get<double>();
  return std::isfinite(out);
}

bool Client::on_message(const std::string& text) {
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    close_with(std::string("malformed message (not JSON): ") + e.what() + "; closing");
    return false;
  }
  if (!m.is_object() || !m.contains("t") || !m["t"].is_string()) {
    close_with("malformed message: expected a JSON object with a \"t\" string; closing");
    return false;
  }
  const std::string t = m["t"].get<std::string>();
  if (t == "ack") {
    if (m.contains("seq") && m["seq"].is_number_unsigned()) {
      acked_ = std::max(acked_, m["seq"].get<std::uint32_t>());
      if (in_flight > 0) --in_flight;
    }
    server_.notify();
    return true;
  }
  std::string refuse;
  {
    std::lock_guard<std::mutex> lock(mutex);
    double a = 0, b = 0, c = 0;
    const auto id = m.contains("id") && m["id"].is_number_unsigned() ? m["id"].get<std::uint32_t>() : 0u;
    if (t == "hello" || t == "size") {
      if (!finite_number(m, "w", a) || !finite_number(m, "h", b) || a != std::floor(a) || b != std::floor(b))
        refuse = t + ": \"w\" and \"h\" must be whole numbers";
      else if (a < 1 || b < 1 || a > kMaxSide || b > kMaxSide)
        refuse = t + ": a view of " + std::to_string((long long)a) + "x" + std::to_string((long long)b) +
                 " pixels is refused; each side must be 1.." + std::to_string(kMaxSide);
      else {
        (t == "hello" ? pending.hello : pending.resize) = true;
        pending.w = (int)a;
        pending.h = (int)b;
      }
    } else if (t == "pan") {
      if (!finite_number(m, "dx", a) || !finite_number(m, "dy", b) || std::abs(a) > 1e7 || std::abs(b) > 1e7)
        refuse = "pan: \"dx\" and \"dy\" must be finite numbers of pixels (at most 1e7)";
      else
        pending.ops.push_back({'p', a, b, 0});
    } else if (t == "zoom") {
      if (!finite_number(m, "f", a) || !(a > 0) || a > 1e3 || a < 1e-3)
        refuse = "zoom: \"f\" must be a finite factor in [0.001, 1000], not 0 or negative";
      else if (!finite_number(m, "x", b) || !finite_number(m, "y", c))
        refuse = "zoom: \"x\" and \"y\" (the pixel to zoom about) must be finite numbers";
      else
        pending.ops.push_back({'z', a, b, c});
    } else if (t == "reset") {
      pending.ops.push_back({'r', 0, 0, 0});
    } else if (t == "level") {
      pending.level = m;
    } else if (t == "shade") {
      pending.shade = m;
    } else {
      refuse = "unknown message type \"" + t + "\"; see frontends/web/PROTOCOL.md";
    }
    if (refuse.empty() && id) pending.last_id = id;
  }
  if (!refuse.empty()) send(error_message(refuse), false);
  server_.notify();
  return true;
}

void Client::close_with(const std::string& why) {
  if (close_after_ || closed) return;
  while (queue_.size() > (writing_ ? 1u : 0u)) queue_.pop_back();   // frames nobody will draw now
  queue_.push_back({error_message(why), false});
  close_after_ = true;
  closing = true;
  if (!writing_) write_next();
}

void Client::send(std::shared_ptr<std::string> bytes, bool binary) {
  if (closed || close_after_) {
    if (binary && in_flight > 0) --in_flight;
    return;
  }
  // Latest frame wins: a frame still waiting behind the one being written is replaced. The one being
  // written may already be acknowledged (its ack read before its write's completion ran): then the
  // frame behind it is the next to go, not a waiting one, and is kept.
  std::size_t busy = writing_ ? 1 : 0;
  if (writing_ && queue_.front().binary && queue_.front().bytes->size() >= 8) {
    std::uint32_t front_seq = 0;
    std::memcpy(&front_seq, queue_.front().bytes->data() + 4, 4);
    if (front_seq <= acked_) busy = 2;
  }
  if (binary && queue_.size() > busy && queue_.back().binary) {
    queue_.back().bytes = std::move(bytes);
    if (in_flight > 0) --in_flight;
    return;
  }
  queue_.push_back({std::move(bytes), binary});
  if (!writing_) write_next();
}

void Client::write_next() {
  if (queue_.empty()) {
    writing_ = false;
    if (close_after_ && !closed) {
      auto self = shared_from_this();
      ws_.async_close(websocket::close_code::policy_error, [self](beast::error_code) { self->finish(); });
    }
    return;
  }
  writing_ = true;
  ws_.binary(queue_.front().binary);
  auto self = shared_from_this();
  ws_.async_write(net::buffer(*queue_.front().bytes), [self](beast::error_code ec, std::size_t) {
    if (ec) return self->finish();
    self->queue_.pop_front();
    self->write_next();
  });
}

void Client::finish() {
  if (closed.exchange(true)) return;
  queue_.clear();
  server_.notify();   // the render thread drops the view
}

// ---- rendering -------------------------------------------------------------------------------

std::shared_ptr<std::string> Server::scene_message(const View& v) const {
  const SceneBuilder& sb = v.scenes();
  const PlotSpec& spec = sb.spec();
  const Scene s = sb.build({});
  nlohmann::json j = {{"t", "scene"}, {"width", v.width()}, {"height", v.height()}};
  // The view's settings, so that the page's controls start where the server does.
  j["level"] = v.automatic() ? nlohmann::json("auto") : nlohmann::json(v.level());
  j["mode"] = mode_name(v.mode());
  j["fps"] = v.target_fps();
  j["how"] = how_name(v.shading().how);
  j["cmap"] = v.shading().cmap;
  j["plot"] = spec.kind == PlotKind::Scatter ? "scatter" : spec.kind == PlotKind::Splom ? "splom" : "pcp";
  j["columns"] = spec.columns;
  nlohmann::json ranges = nlohmann::json::array(), time = nlohmann::json::array();
  for (std::size_t k = 0; k < spec.columns.size(); ++k) {
    ranges.push_back({sb.ranges()[k].first, sb.ranges()[k].second});
    time.push_back(table->column(spec.columns[k]).time);
  }
  j["ranges"] = ranges;
  j["time"] = time;
  // --color-by: the column and each category's colour (the frames mix them by count).
  if (!v.color_by().empty()) {
    const Column& c = table->column(v.color_by());
    const std::vector<Rgba> colors = category_colors(c.categories.size());
    nlohmann::json legend = nlohmann::json::array();
    for (std::size_t k = 0; k < c.categories.size(); ++k) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "#%02x%02x%02x", colors[k].r, colors[k].g, colors[k].b);
      legend.push_back({{"name", c.categories[k]}, {"color", hex}});
    }
    j["color_by"] = v.color_by();
    j["legend"] = legend;
  }
  // Which column each map draws: maps name table columns; the spec's order is the ranges' order.
  auto spec_index = [&](int table_column) {
    for (std::size_t k = 0; k < spec.columns.size(); ++k)
      if ((int)table->column_index(spec.columns[k]) == table_column) return (int)k;
    return 0;
  };
  auto axis = [&](const AxisMap& m, const char* dir) {
    const int k = spec_index(m.column);
    return nlohmann::json{{"dir", dir}, {"pix0", m.pix0}, {"n", m.ncells}, {"lo", sb.ranges()[k].first},
                          {"hi", sb.ranges()[k].second}, {"column", spec.columns[k]}};
  };
  nlohmann::json axes = nlohmann::json::array();
  if (s.primitive == Scene::Primitive::Points) {
    for (const PanelDesc& p : s.panels) {
      axes.push_back(axis(s.maps[p.xmap], "x"));
      axes.push_back(axis(s.maps[p.ymap], "y"));
    }
  } else {
    for (const PcpAxis& a : s.axes) {
      nlohmann::json e = axis(a.y, "pcp");
      e["x"] = a.x_pix;
      axes.push_back(e);
    }
  }
  j["axes"] = axes;
  return std::make_shared<std::string>(j.dump());
}

// A frame's axes for the page: the same ticks and labels `render --axes` draws (raster/axes.h).
std::string axes_json(const std::vector<AxisTicks>& axes) {
  nlohmann::json list = nlohmann::json::array();
  for (const AxisTicks& a : axes) {
    nlohmann::json ticks = nlohmann::json::array();
    for (const Tick& t : a.ticks) ticks.push_back({t.pos, t.label});
    list.push_back({{"dir", a.dir == AxisTicks::Dir::X ? "x" : a.dir == AxisTicks::Dir::Y ? "y" : "pcp"},
                    {"name", a.name},
                    {"offset", a.offset},
                    {"start", a.start},
                    {"end", a.end},
                    {"at", a.at},
                    {"lo", a.lo_label},
                    {"hi", a.hi_label},
                    {"ticks", ticks}});
  }
  return nlohmann::json{{"axes", list}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

template <class T>
void put(std::string& out, std::size_t at, T v) {
  std::memcpy(&out[at], &v, sizeof v);   // little-endian machines only (x86, ARM)
}

std::shared_ptr<std::string> Server::frame_message(Client& c, const ViewFrame& f) {
  const auto t0 = Clock::now();
  Encoding e = options.encoding;
  // auto: JPEG while the view refines or moves (a native frame is exact but more input is coming:
  // the lossless still follows once the camera rests), PNG for the still.
  const bool lossy_still = e == Encoding::Auto && f.converged && f.moved;
  if (e == Encoding::Auto) e = f.converged && !f.moved ? Encoding::Png : Encoding::Jpeg;
  const bool converged = f.converged && !lossy_still && e != Encoding::Jpeg;
  std::vector<std::uint8_t> png_or_jpeg;
  if (e == Encoding::Png) png_or_jpeg = encode_png(*f.image);
  if (e == Encoding::Jpeg) png_or_jpeg = encode_jpeg(*f.image, options.jpeg_quality);
  const std::size_t body = e == Encoding::Raw ? f.image->pixels.size() : png_or_jpeg.size();
  const std::string axes = axes_json(f.axes);
  auto msg = std::make_shared<std::string>(64 + axes.size() + body, '\0');
  std::string& m = *msg;
  put<std::uint32_t>(m, 0, 0x31544d41u);
  put<std::uint32_t>(m, 4, ++c.seq);
  put<std::uint32_t>(m, 8, (std::uint32_t)f.image->width);
  put<std::uint32_t>(m, 12, (std::uint32_t)f.image->height);
  put<std::uint32_t>(m, 16, (std::uint32_t)f.info.level);
  const std::uint32_t code = e == Encoding::Raw ? 0 : e == Encoding::Png ? 1 : 2;
  put<std::uint32_t>(m, 20, (converged ? 1u : 0u) | code << 8);
  put<double>(m, 24, f.camera.zoom);
  put<double>(m, 32, f.camera.off_x);
  put<double>(m, 40, f.camera.off_y);
  put<float>(m, 48, (float)f.info.total_ms);
  put<float>(m, 52, (float)(f.shade_ms + std::chrono::duration<double, std::milli>(Clock::now() - t0).count()));
  put<std::uint32_t>(m, 56, c.applied_id);
  put<std::uint32_t>(m, 60, (std::uint32_t)axes.size());
  std::memcpy(&m[64], axes.data(), axes.size());
  std::memcpy(&m[64 + axes.size()], e == Encoding::Raw ? f.image->pixels.data() : png_or_jpeg.data(), body);
  return msg;
}

// Applies what the client sent and renders its next frame if it needs one and may have one.
// Returns whether a frame was rendered.
bool Server::serve_client(const std::shared_ptr<Client>& c) {
  Pending p;
  {
    std::lock_guard<std::mutex> lock(c->mutex);
    std::swap(p, c->pending);
  }
  auto refuse = [&](const std::string& why) { post(c, error_message(why), false); };
  try {
    if (p.hello) {
      if (c->view) {
        refuse("hello: this view exists already; send size to resize it");
      } else {
        c->view = std::make_unique<View>(session, job, table, p.w, p.h);
        if (hooks.frame) c->view->set_frame_hook(hooks.frame);
        if (hooks.prepare) c->view->set_prepare_hook(hooks.prepare);
        post(c, scene_message(*c->view), false);
      }
    }
    if (!c->view) {
      if (!p.ops.empty() || p.resize || p.level || p.shade) refuse("send hello with the view's size first");
      return false;
    }
    if (p.resize && (p.w != c->view->width() || p.h != c->view->height())) {
      c->view->resize(p.w, p.h);
      post(c, scene_message(*c->view), false);
    }
  } catch (const InputError& e) {
    refuse(e.what());
  }
  bool refused_camera = false;
  for (const Pending::CameraOp& op : p.ops) {
    try {
      if (op.kind == 'p') c->view->pan(op.a, op.b);
      if (op.kind == 'z') c->view->zoom_about(op.a, op.b, op.c);
      if (op.kind == 'r') c->view->reset();
    } catch (const InputError& e) {
      refuse(std::string("camera refused, the view stays where it was: ") + e.what());
      refused_camera = true;
    }
  }
  if (p.last_id) c->applied_id = p.last_id;
  if (!p.ops.empty()) {   // the camera has not rested yet
    c->still_at = Clock::now() + kStillRest;
    c->sort_owed = true;
  }
  const bool rested = Clock::now() >= c->still_at;
  if (c->still_owed && rested) {
    c->view->want_still();
    c->still_owed = false;
  }
  try {
    if (p.level) {
      const nlohmann::json& m = *p.level;
      const std::string mode = m.contains("mode") && m["mode"].is_string() ? m["mode"].get<std::string>() : "isotropic";
      double fps = 10;
      if (m.contains("fps") && !(finite_number(m, "fps", fps) && fps > 0 && fps <= 1000))
        throw InputError("level: \"fps\" must be a frame rate in (0, 1000]");
      int level = 0;
      if (!(m.contains("level") && m["level"].is_string() && m["level"].get<std::string>() == "auto")) {
        double l = 0;
        if (!finite_number(m, "level", l) || l != std::floor(l) || l < 1 || l > 64)
          throw InputError("level: \"level\" must be \"auto\" or a whole number 1..64");
        level = (int)l;
      }
      c->view->set_level(level, parse_mode(mode), fps);
    }
    if (p.shade) {
      const nlohmann::json& m = *p.shade;
      const std::string how = m.contains("how") && m["how"].is_string() ? m["how"].get<std::string>() : "eq_hist";
      const std::string cmap = m.contains("cmap") && m["cmap"].is_string() ? m["cmap"].get<std::string>() : "fire";
      c->view->set_shading(parse_how(how), cmap);
    }
  } catch (const InputError& e) {
    refuse(e.what());
  }
  // A refused camera step gets a frame even when nothing changed: it shows the page the camera the
  // server kept, so that the page takes it at once instead of at the next move.
  if (c->closing || c->in_flight >= kInFlight || !(c->view->needs_frame() || refused_camera)) {
    // Rested with nothing to draw: sort now for the camera's zoom what its next pan would sort.
    if (!c->closing && rested && c->sort_owed && !c->view->needs_frame()) {
      c->sort_owed = false;
      return c->view->prepare();
    }
    return false;
  }
  const ViewFrame f = c->view->render();
  ++c->in_flight;
  post(c, frame_message(*c, f), true);
  c->still_owed = options.encoding == Encoding::Auto && f.converged && f.moved;
  if (c->still_owed) c->still_at = Clock::now() + kStillRest;
  return true;
}

void Server::render_loop() {
  std::size_t turn = 0;
  while (!stopping) {
    std::vector<std::shared_ptr<Client>> list, gone;
    {
      std::lock_guard<std::mutex> lock(mutex);
      work = false;
      for (auto& c : clients) (c->closed ? gone : list).push_back(c);
      clients = list;
    }
    for (auto& g : gone) g->view.reset();   // its device buffers go back here, on this thread
    if (!gone.empty()) {
      gone.clear();
      // A view's frames are megabytes of host memory (images, encodings) that glibc keeps in its
      // arenas after they are freed; give them back, so memory returns to idle when clients leave.
      malloc_trim(0);
    }
    bool busy = false;
    for (std::size_t k = 0; k < list.size() && !stopping; ++k) {
      const auto& c = list[(turn + k) % list.size()];
      try {
        busy |= serve_client(c);
      } catch (const std::exception& e) {
        // A device or runtime error in one view: that client is told and dropped; the server serves on.
        err << "amortile: view failed: " << e.what() << "\n";
        post(c, error_message(std::string("the view failed: ") + e.what()), false);
        c->view.reset();
      }
    }
    ++turn;
    if (!busy) {
      // Until the next rest falls due (one already due waits for what holds it: an ack, a frame).
      const auto now = Clock::now();
      auto until = now + std::chrono::milliseconds(200);
      for (const auto& c : list)
        if ((c->still_owed || c->sort_owed) && c->still_at > now) until = std::min(until, c->still_at);
      std::unique_lock<std::mutex> lock(mutex);
      wake.wait_until(lock, until, [&] { return work || stopping.load(); });
    }
  }
  std::lock_guard<std::mutex> lock(mutex);
  for (auto& c : clients) c->view.reset();
}

}  // namespace

std::string serve_help() {
  std::ostringstream o;
  o << "usage: amortile serve --data PATH --plot scatter|splom|pcp [PLOT OPTIONS] [--port N] [--bind ADDRESS]\n\n"
       "Serves an interactive view of the table to a browser: prints `open http://127.0.0.1:PORT/`; drag to\n"
       "pan, wheel to zoom about the cursor, double-click to reset. Each tab has its own camera, history and\n"
       "level; frames are amortized while the view moves and converge to the exact native render while it\n"
       "rests. Example:\n"
       "  amortile serve --data data/flights-3m.csv.gz --plot pcp --columns day,hour,delay,distance\n\n"
       "Without --amort the level is automatic at --target-fps (default 10). Frames: a 64-byte header and\n"
       "the image (frontends/web/PROTOCOL.md). Binds 127.0.0.1 unless --bind says otherwise: use an SSH\n"
       "tunnel (ssh -L 8080:127.0.0.1:8080 HOST) to reach a remote server. Under mpirun rank 0 serves and\n"
       "every rank renders its share of each frame (mpirun -n 4 amortile serve --data 'parts/*.csv' ...).\n\n"
       "options:\n";
  o << options_help(serve_options());
  o << "\nexit codes: 0 stopped by SIGINT/SIGTERM, 1 bad input (options, data, a port in use), 2 device error\n";
  return o.str();
}

ServeSetup parse_serve(const std::vector<std::string>& args) {
  OptionMap o = parse_option_list("serve", args, serve_options());
  ServeSetup setup;
  ServeOptions& so = setup.options;
  if (o.count("bind")) so.bind = o["bind"];
  if (o.count("port")) so.port = parse_int("port", o["port"], 0, 65535);
  if (o.count("max-clients")) so.max_clients = parse_int("max-clients", o["max-clients"], 1, 256);
  if (o.count("jpeg-quality")) so.jpeg_quality = parse_int("jpeg-quality", o["jpeg-quality"], 1, 100);
  if (o.count("encoding")) {
    const std::string e = o["encoding"];
    if (e == "auto") so.encoding = Encoding::Auto;
    else if (e == "raw") so.encoding = Encoding::Raw;
    else if (e == "png") so.encoding = Encoding::Png;
    else if (e == "jpeg") so.encoding = Encoding::Jpeg;
    else throw InputError("--encoding '" + e + "': use auto, raw, png or jpeg");
  }
  for (const char* k : {"bind", "port", "max-clients", "jpeg-quality", "encoding"}) o.erase(k);
  if (!o.count("amort")) {
    o["amort"] = "auto";
    if (!o.count("target-fps")) o["target-fps"] = "10";
  }
  boost::system::error_code ec;
  net::ip::make_address(so.bind, ec);
  if (ec) throw InputError("--bind '" + so.bind + "' is not an IP address (e.g. 127.0.0.1 or ::1)");
  setup.job = validate_render(o, false);
  setup.device = o.count("device") ? o["device"] : "";
  return setup;
}

int run_serve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  const ServeSetup setup = parse_serve(args);
  Session session;
  session.device_selector = setup.device;
  err << "amortile: loading " << setup.job.data << " ..." << std::endl;
  ProgressLine progress{!setup.job.quiet && isatty(fileno(stderr)) != 0, err, {}};
  PreparedJob prepared = prepare_render(setup.job, session, progress, err);
  return serve_prepared(setup, session, prepared, {}, out, err);
}

int serve_prepared(const ServeSetup& setup, Session& session, PreparedJob& prepared, ViewHooks hooks,
                   std::ostream& out, std::ostream& err) {
  const ServeOptions& so = setup.options;
  boost::system::error_code ec;
  const net::ip::address address = net::ip::make_address(so.bind, ec);
  auto server = std::make_unique<Server>(session, err);
  server->options = so;
  server->job = setup.job;
  server->hooks = std::move(hooks);
  const auto t0 = setup.started;
  ProgressLine progress{!server->job.quiet && isatty(fileno(stderr)) != 0, err, {}};
  server->table = prepared.table;
  // The device and the table upload now, so that the first view does not wait for them.
  server->session.device_table(server->job, prepared.key, *server->table, progress);
  server->session.pass(server->job);
  const std::size_t rows = server->job.spec.whole ? server->job.spec.whole->rows : server->table->rows;
  err << "amortile: " << rows << " rows of " << server->job.data << " on "
      << server->session.rt().device_label() << " in "
      << std::chrono::duration<double>(Clock::now() - t0).count() << " s" << std::endl;

  tcp::endpoint endpoint(address, (unsigned short)so.port);
  tcp::acceptor& acc = server->acceptor;
  acc.open(endpoint.protocol(), ec);
  if (!ec) acc.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acc.bind(endpoint, ec);
  if (ec == net::error::address_in_use)
    throw InputError("port " + std::to_string(so.port) + " on " + so.bind +
                     " is in use; give another with --port N (--port 0 picks a free one)");
  if (!ec) acc.listen(net::socket_base::max_listen_connections, ec);
  if (ec) throw InputError("cannot listen on " + so.bind + ":" + std::to_string(so.port) + ": " + ec.message());
  const int port = acc.local_endpoint().port();
  const std::string host = address.is_v6() ? "[" + so.bind + "]" : so.bind;

  // Signals go to the main thread only (blocked before the other threads start, which inherit it).
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  ::signal(SIGPIPE, SIG_IGN);
  server->accept();
  std::thread network([&] {
    // A handler that throws (a bug, or memory running out for one client) must not stop the server.
    for (;;) {
      try {
        server->ioc.run();
        return;
      } catch (const std::exception& e) {
        err << "amortile: network error: " << e.what() << std::endl;
      }
    }
  });
  std::thread render([&] { server->render_loop(); });
  out << "open http://" << host << ":" << port << "/" << std::endl;
  int sig = 0;
  sigwait(&signals, &sig);
  err << "amortile: stopping (" << (sig == SIGINT ? "SIGINT" : "SIGTERM") << ")" << std::endl;
  server->stopping = true;
  server->wake.notify_all();
  render.join();
  server->ioc.stop();
  network.join();
  pthread_sigmask(SIG_UNBLOCK, &signals, nullptr);
  return 0;
}

}  // namespace amortile
