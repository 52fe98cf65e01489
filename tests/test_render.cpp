// Renderer: pixels where the world-to-pixel mapping says, deterministic bytes, PNG and MP4
// that decode, and the `crowdgail render` commands end to end (small images, < 10 s).
#include <doctest/doctest.h>

#include <png.h>
#include <sys/wait.h>
#include "cli_util.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "render/canvas.h"
#include "render/figure.h"
#include "render/image.h"
#include "render/video.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::test::fresh_dir;
using namespace cg;
using namespace cg::render;

using cg::test::slurp;

namespace {

/// n agents on a circle of radius 3 m walking straight to the opposite side in `steps`
/// steps of 0.25 s, each displaced sideways by up to `bend` metres.
TrajectorySet crossing(int n, int steps, double bend, int episode = 0) {
  TrajectorySet s;
  for (int i = 0; i < n; ++i) {
    AgentTrajectory a;
    a.episode = episode;
    a.agent = i;
    a.radius = 0.3;
    const double ang = 2 * std::numbers::pi * i / n;
    const Vec2 start{3 * std::cos(ang), 3 * std::sin(ang)}, side{-std::sin(ang), std::cos(ang)};
    a.goal = -start;
    for (int k = 0; k <= steps; ++k) {
      const double u = static_cast<double>(k) / steps;
      a.points.push_back(
          {k, 0.25 * k, start + (a.goal - start) * u + side * (bend * std::sin(std::numbers::pi * u)), {}});
    }
    s.trajectories.push_back(a);
  }
  return s;
}

Image decode(const std::string& png_bytes) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  REQUIRE(png_image_begin_read_from_memory(&img, png_bytes.data(), png_bytes.size()));
  img.format = PNG_FORMAT_RGBA;
  Image out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.rgba.resize(PNG_IMAGE_SIZE(img));
  REQUIRE(png_image_finish_read(&img, nullptr, out.rgba.data(), 0, nullptr));
  return out;
}

int run(const std::string& cmd) {
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

const Color kWhite{255, 255, 255, 255};

}  // namespace

TEST_CASE("canvas: size, white background, exact colour inside a disc, ramp on its edge") {
  Canvas c(64, 48);
  Image img;
  c.clear(kWhite);
  c.fill_circle({20.0, 24.0}, 10.0, {200, 30, 40});
  c.finish(img);
  REQUIRE(img.width == 64);
  REQUIRE(img.height == 48);
  REQUIRE(img.rgba.size() == 64u * 48u * 4u);
  CHECK(img.at(0, 0) == kWhite);
  CHECK(img.at(63, 47) == kWhite);
  CHECK(img.at(20, 24) == Color{200, 30, 40, 255});
  CHECK(img.at(45, 10) == kWhite);
  // Rows are top-down: a disc near the top shows in the first rows.
  c.clear(kWhite);
  c.fill_rect({0, 0}, {64, 4}, {0, 0, 0});
  c.finish(img);
  CHECK(img.at(30, 1) == Color{0, 0, 0, 255});
  CHECK(img.at(30, 40) == kWhite);
  // Anti-aliasing: the disc's right edge at x = 30.5 halves pixel 30 ([30, 31]); pixel 29
  // is inside, pixel 31 outside.
  c.clear(kWhite);
  c.fill_circle({20.0, 24.5}, 10.5, {0, 0, 0});
  c.finish(img);
  const Color edge = img.at(30, 24);
  CHECK(edge.r > 100);
  CHECK(edge.r < 155);
  CHECK(img.at(29, 24).r < 10);
  CHECK(img.at(31, 24) == kWhite);
}

TEST_CASE("canvas: discs, rings and strokes have the coverage of their distance field, pixel by pixel") {
  // Black on white, so a pixel's red channel is 255 x (1 - coverage), with coverage the
  // one-pixel ramp clamp(reach - |d - mid|, 0, 1) at the pixel's centre.
  Canvas c(80, 60);
  Image img;
  const auto coverage = [](double reach, double d_minus_mid) {
    return std::clamp(reach - std::abs(d_minus_mid), 0.0, 1.0);
  };
  const auto expect = [&](auto&& cov_at) {
    int worst = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const double want = 255.0 * (1.0 - cov_at(x + 0.5, y + 0.5));
        worst = std::max(worst, static_cast<int>(std::ceil(std::abs(img.at(x, y).r - want))));
      }
    return worst;
  };
  c.clear(kWhite);
  c.fill_circle({30.3, 24.7}, 9.6, {0, 0, 0});
  c.finish(img);
  CHECK(expect([&](double x, double y) { return coverage(10.1, std::hypot(x - 30.3, y - 24.7)); }) <= 1);
  c.clear(kWhite);
  c.ring({40.2, 30.6}, 12.4, 3.0, {0, 0, 0});  // radii 10.9 .. 13.9
  c.finish(img);
  CHECK(expect([&](double x, double y) { return coverage(2.0, std::hypot(x - 40.2, y - 30.6) - 12.4); }) <= 1);
  // A straight polyline 3 px wide along y = 20.25, away from its ends: rows 18 and 21 are
  // the ramps (coverage 0.25 and 0.75), rows 19 and 20 full.
  c.clear(kWhite);
  const Vec2 line[] = {{2, 20.25}, {40, 20.25}, {78, 20.25}};
  c.polyline(line, 3.0, {0, 0, 0});
  c.finish(img);
  for (int x = 10; x < 70; ++x) {
    CHECK(std::abs(img.at(x, 18).r - 191.25) <= 1);
    CHECK(img.at(x, 19).r == 0);
    CHECK(img.at(x, 20).r == 0);
    CHECK(std::abs(img.at(x, 21).r - 63.75) <= 1);
    CHECK(img.at(x, 17) == kWhite);
    CHECK(img.at(x, 22) == kWhite);
  }
}

TEST_CASE("text is drawn from the DejaVu glyph atlas and measured") {
  Canvas c(200, 40);
  Image img;
  c.clear(kWhite);
  CHECK(c.text_width("x (m)", 14) > 20);
  CHECK(c.text_width("x (m)", 28) > 1.8 * c.text_width("x (m)", 14));
  c.text({100, 20}, "crowdgail 0.25 s", 16, {0, 0, 0}, Align::Center, Align::Center);
  c.finish(img);
  int dark = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) dark += img.at(x, y).r < 100;
  CHECK(dark > 60);
  CHECK(img.at(2, 2) == kWhite);
}

TEST_CASE("canvas: shapes and text keep the call order (they are drawn by two shaders)") {
  Canvas c(120, 60);
  Image img;
  c.clear(kWhite);
  const Color blue{31, 119, 180}, red{214, 39, 40}, green{44, 160, 44};
  c.fill_rect({0, 0}, {120, 60}, blue);
  c.text({60, 30}, "HHHHHHHHHH", 30, {0, 0, 0}, Align::Center, Align::Center);  // over the rect
  c.fill_circle({30, 30}, 16, red);                                             // over the text
  c.fill_circle({90, 30}, 16, green);
  c.text({90, 30}, "HHH", 20, {255, 255, 255}, Align::Center, Align::Center);  // over the disc
  c.finish(img);
  bool red_covers = true;
  int white_on_green = 0, black_on_blue = 0;
  for (int y = 0; y < 60; ++y) {
    for (int x = 0; x < 120; ++x) {
      const double dr = std::hypot(x + 0.5 - 30, y + 0.5 - 30), dg = std::hypot(x + 0.5 - 90, y + 0.5 - 30);
      const Color p = img.at(x, y);
      if (dr < 14) red_covers = red_covers && p == Color{red.r, red.g, red.b, 255};
      if (dg < 14) white_on_green += p.r > 200 && p.g > 200 && p.b > 200;
      if (dr > 18 && dg > 18) black_on_blue += p.r < 40 && p.g < 40 && p.b < 40;
    }
  }
  CHECK(red_covers);
  CHECK(white_on_green > 20);
  CHECK(black_on_blue > 20);
}

TEST_CASE("canvas: small shapes after text (drawn by the text program) have the shape program's pixels") {
  // Shapes of at most kSampledShapeArea pixels that follow a glyph run are drawn by the text
  // program, through the atlas's full-coverage texel; queued before any text, the same shapes
  // are drawn by the shape program. Translucent colours and edge ramps so alpha must be exact.
  const auto shapes = [](Canvas& c) {
    c.fill_circle({100.5, 20.25}, 9.3, {200, 30, 40, 180});
    c.ring({130, 20}, 8, 1.5, {31, 119, 180, 200});
    c.line({90, 45}, {150, 52}, 1.2, {0, 0, 0, 120});
    const Vec2 tri[] = {{160, 10}, {175, 40}, {150, 38}};
    c.fill_convex(tri, {44, 160, 44, 90});
  };
  const auto words = [](Canvas& c) { c.text({4, 30}, "t = 1.25 s", 14, {0, 0, 0}, Align::Start, Align::Center); };
  Canvas a(180, 60), b(180, 60);
  Image after_text, before_text;
  a.clear(kWhite);
  words(a);
  shapes(a);
  a.finish(after_text);
  b.clear(kWhite);
  shapes(b);
  words(b);
  b.finish(before_text);
  CHECK(after_text.rgba == before_text.rgba);
  int marked = 0;  // the shapes are there at all (a blank texel would have hidden them)
  for (int x = 90; x < 180; ++x) marked += after_text.at(x, 20) != kWhite;
  CHECK(marked > 20);
}

TEST_CASE("WorldToPixel: equal aspect, centred, invertible") {
  const WorldToPixel m = WorldToPixel::fit({-2, -1, 2, 1}, 10, 20, 400, 100);
  CHECK(m.scale == doctest::Approx(50.0));  // 100 px / 2 m limits; 400 px / 4 m would allow 100
  const Vec2 centre = m({0, 0});
  CHECK(centre.x == doctest::Approx(210));
  CHECK(centre.y == doctest::Approx(70));
  CHECK(m({0, 1}).y == doctest::Approx(20));  // y up in the world is up in the image
  const Vec2 back = m.to_world(m({1.25, -0.5}));
  CHECK(back.x == doctest::Approx(1.25));
  CHECK(back.y == doctest::Approx(-0.5));
}

TEST_CASE("position_at interpolates between steps and drops agents before they entered and after they left") {
  const TrajectorySet s = crossing(1, 4, 0.0);
  const AgentTrajectory& a = s.trajectories[0];
  const auto mid = position_at(a, 0.125, 1.0);
  REQUIRE(mid);
  CHECK(mid->x == doctest::Approx(3 - 6 * 0.125));
  CHECK(position_at(a, -0.1, 1.0)->x == doctest::Approx(3));  // within half a step of its first point
  CHECK_FALSE(position_at(a, -1, 1.0));                        // before it entered
  CHECK(position_at(a, 5, 1.0)->x == doctest::Approx(-3));  // stays at its goal
  CHECK_FALSE(position_at(a, 5, 10.0));                     // removed long before the end
}

TEST_CASE("episode frame: agents, goals and background where the mapping says; same bytes twice") {
  const TrajectorySet rollout = crossing(5, 24, 0.8), expert = crossing(5, 24, 0.4);
  Scene scene;
  scene.name = "test";
  Obstacle box;
  box.kind = Obstacle::Kind::Box;
  box.vertices = {{-0.4, -0.4}, {0.4, -0.4}, {0.4, 0.4}, {-0.4, 0.4}};
  scene.obstacles.push_back(box);
  const std::vector<Layer> layers = {{"agent", rollout.episode(0), true, nullptr},
                                     {"expert", expert.episode(0), false, nullptr}};
  FigureOptions o;
  o.width = 320;
  o.height = 300;
  o.title = "frame test";
  const Bounds world = extent(&scene, layers);
  const WorldToPixel view = frame_view(world, o);
  Canvas c(o.width, o.height);
  Image img;
  draw_episode_frame(c, &scene, layers, 0.0, view, o, img);
  REQUIRE(img.width == 320);
  REQUIRE(img.height == 300);
  for (const AgentTrajectory& a : rollout.trajectories) {
    const auto [x, y] = view.pixel(a.points.front().position);
    CHECK(img.at(x, y) == palette::series(a.agent));
    const auto [gx, gy] = view.pixel(a.goal);
    CHECK(img.at(gx, gy) == palette::kGoal);
  }
  const auto [ox, oy] = view.pixel({0, 0});
  CHECK(img.at(ox, oy) == palette::kObstacle);
  const auto [bx, by] = view.pixel({world.xmax - 0.15, world.ymin + 0.15});
  CHECK(img.at(bx, by) == kWhite);

  // Halfway through, agent 0 is where the trajectory says (3 s of 6 s: x = 0, y = 0.8).
  draw_episode_frame(c, &scene, layers, 3.0, view, o, img);
  const auto [hx, hy] = view.pixel({0.0, 0.8});
  CHECK(img.at(hx, hy) == palette::series(0));

  draw_episode_frame(c, &scene, layers, 2.1, view, o, img);
  const std::string first = encode_png(img);
  draw_episode_frame(c, &scene, layers, 2.1, view, o, img);
  CHECK(encode_png(img) == first);
  Canvas fresh(o.width, o.height);  // a second context gives the same bytes too
  draw_episode_frame(fresh, &scene, layers, 2.1, view, o, img);
  CHECK(encode_png(img) == first);

  // draw_episode_frames queues frame k + 1 while frame k is pending: the same pixels, in order.
  const auto time_s = [](int k) { return 0.7 * k; };
  std::vector<std::vector<std::uint8_t>> one_by_one, piped;
  for (int k = 0; k < 5; ++k) {
    draw_episode_frame(c, &scene, layers, time_s(k), view, o, img);
    one_by_one.push_back(img.rgba);
  }
  std::vector<int> order;
  draw_episode_frames(fresh, &scene, layers, 5, time_s, view, o, img, [&](int k, Image& frame) {
    order.push_back(k);
    piped.push_back(frame.rgba);
  });
  CHECK(order == std::vector<int>{0, 1, 2, 3, 4});
  CHECK(piped == one_by_one);
  CHECK(one_by_one[1] != one_by_one[2]);  // the frames differ, so the order is checked
  CHECK_FALSE(fresh.pending());
  // A failing sink leaves the canvas usable.
  CHECK_THROWS(draw_episode_frames(fresh, &scene, layers, 5, time_s, view, o, img, [](int k, Image&) {
    if (k == 1) throw std::runtime_error("sink");
  }));
  CHECK_FALSE(fresh.pending());
  draw_episode_frame(fresh, &scene, layers, 2.1, view, o, img);
  CHECK(encode_png(img) == first);
}

TEST_CASE("canvas: finish_async() then collect() gives finish()'s pixels; shapes may be queued between") {
  Canvas c(80, 60);
  Image a, b, async_a, async_b;
  const auto frame_a = [](Canvas& cv) {
    cv.clear(kWhite);
    cv.fill_circle({30, 30}, 12, {200, 30, 40});
    cv.text({4, 50}, "a", 12, {0, 0, 0});
  };
  const auto frame_b = [](Canvas& cv) {
    cv.clear({240, 240, 240});
    cv.ring({50, 25}, 10, 2, {31, 119, 180});
  };
  frame_a(c);
  c.finish(a);
  frame_b(c);
  c.finish(b);
  frame_a(c);
  c.finish_async();
  CHECK(c.pending());
  CHECK_THROWS_AS(c.finish_async(), std::logic_error);
  CHECK_THROWS_AS(c.finish(async_a), std::logic_error);
  CHECK_THROWS_AS(c.resize(200, 200), std::logic_error);  // would reallocate the pending frame
  frame_b(c);  // queued while frame a is rasterised
  c.collect(async_a);
  CHECK_FALSE(c.pending());
  CHECK_THROWS_AS(c.collect(async_b), std::logic_error);
  c.finish_async();
  c.collect(async_b);
  CHECK(async_a.rgba == a.rgba);
  CHECK(async_b.rgba == b.rgba);
  CHECK(a.rgba != b.rgba);
}

TEST_CASE("PNG: libpng reads back the same pixels; written atomically") {
  Canvas c(90, 70);
  Image img;
  c.clear(kWhite);
  c.fill_triangle({10, 60}, {45, 5}, {80, 60}, palette::kGoal);
  c.ring({45, 40}, 15, 3, palette::kComfort);
  c.finish(img);
  for (PngSpeed speed : {PngSpeed::Fast, PngSpeed::Small}) {
    const Image back = decode(encode_png(img, speed));
    REQUIRE(back.width == img.width);
    REQUIRE(back.height == img.height);
    CHECK(back.rgba == img.rgba);  // opaque image: RGB round-trips, alpha reads as 255
  }
  const fs::path dir = fresh_dir("png");
  write_png((dir / "a.png").string(), img);
  CHECK(decode(slurp(dir / "a.png")).rgba == img.rgba);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  CHECK(files == 1);  // no temporary left behind
  AsyncPngWriter w(2);
  for (int k = 0; k < 4; ++k) {
    Image copy = img;
    std::string name = "f";  // (built stepwise: GCC 12 warns falsely on "f" + to_string(k) + ".png")
    name += std::to_string(k);
    name += ".png";
    w.submit((dir / name).string(), copy);
  }
  w.wait();
  CHECK(decode(slurp(dir / "f3.png")).rgba == img.rgba);
  Image bad = img;
  w.submit((dir / "missing_dir" / "x.png").string(), bad);
  CHECK_THROWS(w.wait());
}

TEST_CASE("PNG: the fast encoder (igzip) round-trips widths that are not a multiple of 4 and noise") {
  // Noise does not compress: igzip falls back to stored blocks, which must fit its output buffer.
  // Widths 1, 3, 5, 6, 7 exercise the 4-pixel packing loop's remainder.
  std::uint32_t state = 12345;
  for (const int width : {1, 3, 5, 6, 7, 101}) {
    Image img;
    img.width = width;
    img.height = 37;
    img.rgba.resize(static_cast<std::size_t>(width) * img.height * 4);
    for (std::size_t i = 0; i < img.rgba.size(); ++i) {
      state = state * 1664525u + 1013904223u;
      img.rgba[i] = i % 4 == 3 ? 255 : static_cast<std::uint8_t>(state >> 24);
    }
    const std::string fast = encode_png(img, PngSpeed::Fast);
    CHECK(fast.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0);
    CHECK(decode(fast).rgba == img.rgba);
    CHECK(decode(encode_png(img, PngSpeed::Small)).rgba == img.rgba);
  }
}

TEST_CASE("strip: frames x rows cells, red agents in every frame") {
  const TrajectorySet a = crossing(3, 12, 0.5), b = crossing(3, 12, 0.0);
  const std::vector<Layer> rows = {{"bent", a.episode(0), false, nullptr}, {"straight", b.episode(0), false, nullptr}};
  Canvas c(64, 64);
  Image img;
  draw_strip(c, nullptr, rows, 3, 160, img);
  REQUIRE(img.width == 480);
  REQUIRE(img.height == 320);
  for (int r = 0; r < 2; ++r)
    for (int k = 0; k < 3; ++k) {
      int red = 0, green = 0;
      for (int y = r * 160; y < (r + 1) * 160; ++y)
        for (int x = k * 160; x < (k + 1) * 160; ++x) {
          red += img.at(x, y) == palette::kStripAgent;
          green += img.at(x, y) == palette::kGoal;
        }
      CHECK(red > 30);
      if (k < 2) CHECK(green > 5);  // in the last frame the agents stand on their goals
    }
}

TEST_CASE("chart: CSV errors name FILE:LINE:COLUMN; bars in method colours") {
  const fs::path dir = fresh_dir("chart");
  const std::string bad = (dir / "bad.csv").string();
  write_file_atomic(bad, "method,metric,mean,std\nGAIL,success,0.8,0.1\nCrowdGAIL,success,high,0.1\n");
  try {
    read_chart_csv(bad);
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).rfind(bad + ":3:19:", 0) == 0);
  }
  write_file_atomic(bad, "method,mean,std\nGAIL,0.8,0.1\n");
  CHECK_THROWS_WITH_AS(read_chart_csv(bad), doctest::Contains("no column 'metric'"), InputError);
  write_file_atomic(bad, "method,metric,mean,std\nGAIL,success,0.8,-1\n");
  CHECK_THROWS_WITH_AS(read_chart_csv(bad), doctest::Contains(":2:18:"), InputError);

  const std::string good = (dir / "fig3.csv").string();
  write_file_atomic(good, "method,metric,mean,std\nGAIL,success,0.8,0.1\nCrowdGAIL,success,0.9,0.05\n"
                          "GAIL,time,12,1.5\nCrowdGAIL,time,10,1\n");
  const auto bars = read_chart_csv(good);
  REQUIRE(bars.size() == 4);
  CHECK(bars[3].method == "CrowdGAIL");
  CHECK(bars[3].mean == 10);
  Canvas c(64, 64);
  Image img;
  FigureOptions o;
  o.width = 600;
  o.height = 360;
  draw_chart(c, bars, o, img);
  int m0 = 0, m1 = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      m0 += img.at(x, y) == palette::series(0);
      m1 += img.at(x, y) == palette::series(1);
    }
  CHECK(m0 > 1000);  // two bars each
  CHECK(m1 > 1000);
}

TEST_CASE("video: an H.264 MP4 that decodes with the frame count and size written") {
  const fs::path dir = fresh_dir("video");
  const std::string path = (dir / "v.mp4").string();
  Canvas c(160, 128);
  Image img;
  {
    VideoWriter w(path, 160, 128, {10, 20, "veryfast", 2});
    for (int k = 0; k < 23; ++k) {
      c.clear(kWhite);
      c.fill_circle({20.0 + 5 * k, 64.0}, 12, palette::series(0));
      c.finish(img);
      w.add_frame(img);
    }
    w.finish();
    CHECK(w.frames() == 23);
  }
  const VideoInfo info = probe_video(path);
  CHECK(info.frames == 23);
  CHECK(info.width == 160);
  CHECK(info.height == 128);
  CHECK(info.codec == "h264");
  CHECK(info.pix_fmt == "yuv420p");
  CHECK(info.fps == doctest::Approx(10));
  CHECK_THROWS_AS(VideoWriter((dir / "odd.mp4").string(), 161, 128), std::invalid_argument);
  {
    VideoWriter w((dir / "dropped.mp4").string(), 160, 128);
    // add_frame(Image&) above handed back a spare buffer of any size (empty when the encoding
    // thread had none free yet), so the frame is drawn again.
    c.finish(img);
    w.add_frame(img);
  }  // no finish(): nothing left behind
  CHECK_FALSE(fs::exists(dir / "dropped.mp4"));
  CHECK_THROWS_AS(probe_video((dir / "none.mp4").string()), InputError);
}

TEST_CASE("crowdgail render: scene, panel, strip, chart, video end to end; bad input exits 2") {
  const fs::path dir = fresh_dir("cli");
  const std::string bin = CROWDGAIL_BIN;
  const std::string scene = std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml";
  const std::string err = (dir / "err.txt").string();
  const std::string quiet = " >/dev/null 2>" + err;

  CHECK(run(bin + " render scene --scene " + scene + " --seed 3 --size 300x280 --out " + (dir / "s.png").string() +
            quiet) == 0);
  const Image s = decode(slurp(dir / "s.png"));
  CHECK(s.width == 300);
  CHECK(s.height == 280);

  const std::string expert = (dir / "expert.csv").string(), rollout = (dir / "rollout.csv").string();
  write_trajectory_csv(expert, crossing(4, 16, 0.3, 2));
  write_trajectory_csv(rollout, crossing(4, 16, 0.7, 2));
  CHECK(run(bin + " render panel --demos " + expert + " --rollout " + rollout + " --rollout " + expert +
            " --label A --label B --episode 2 --size 500x260 --out " + (dir / "p.png").string() + quiet) == 0);
  CHECK(decode(slurp(dir / "p.png")).width == 500);
  CHECK(run(bin + " render strip --traj " + rollout + " --frames 4 --cell 100 --out " + (dir / "st.png").string() +
            quiet) == 0);
  CHECK(decode(slurp(dir / "st.png")).width == 400);
  CHECK(run(bin + " render video --traj " + rollout + " --traj " + expert + " --fps 8 --size 160x160 --out " +
            (dir / "v.mp4").string() + quiet) == 0);
  const VideoInfo v = probe_video((dir / "v.mp4").string());
  CHECK(v.frames == 33);  // 4 s at 8 fps, both ends included
  CHECK(v.width == 160);
  const fs::path frames = dir / "frames";
  fs::create_directories(frames);
  CHECK(run(bin + " render video --traj " + rollout + " --fps 2 --size 120x120 --frames " + frames.string() + quiet) ==
        0);
  CHECK(fs::exists(frames / "frame_00008.png"));
  CHECK_FALSE(fs::exists(frames / "frame_00009.png"));

  // Bad input: exit 2, a message, and no output file.
  CHECK(run(bin + " render scene --scene " + scene + " --size 10x10 --out " + (dir / "bad.png").string() + quiet) == 2);
  CHECK(run(bin + " render panel --demos " + expert + " --rollout " + rollout + " --episode 7 --out " +
            (dir / "bad.png").string() + quiet) == 2);
  CHECK(slurp(err).find("no episode 7") != std::string::npos);
  CHECK(run(bin + " render panel --demos " + expert + " --rollout " + rollout + " --label A --label B --out " +
            (dir / "bad.png").string() + quiet) == 2);
  const std::string csv = (dir / "bad.csv").string();
  write_file_atomic(csv, "method,metric,mean,std\nA,m,1,x\n");
  CHECK(run(bin + " render chart --csv " + csv + " --out " + (dir / "bad.png").string() + quiet) == 2);
  CHECK(slurp(err).find(csv + ":2:7:") != std::string::npos);
  CHECK(run(bin + " render video --traj " + rollout + " --size 161x160 --out " + (dir / "bad.mp4").string() + quiet) ==
        2);
  CHECK(run(bin + " render strip --traj " + rollout + " --out " + (dir / "nodir" / "x.png").string() + quiet) == 2);
  CHECK_FALSE(fs::exists(dir / "bad.png"));
  CHECK_FALSE(fs::exists(dir / "bad.mp4"));
}
