// `waymark view` end to end: the page is self-contained, and headless Chromium (Debian
// `chromium`, installed by scripts/install-deps.sh) runs it without script or console
// errors and draws the scene and the body: its screenshot is checked pixel by pixel.
#include <gtest/gtest.h>
#include <png.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;
  const std::uint8_t* at(int x, int y) const { return &rgb[3 * (static_cast<std::size_t>(y) * width + x)]; }
};

Image read_png(const fs::path& path) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  Image out;
  if (!png_image_begin_read_from_file(&img, path.c_str())) return out;
  img.format = PNG_FORMAT_RGB;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.rgb.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, out.rgb.data(), 0, nullptr)) out = Image{};
  return out;
}

std::string chromium() {
  for (const char* c : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
    if (fs::exists(c)) return c;
  return "";
}

// Headless Chromium with the flags this sandboxed machine needs (no GPU: SwiftShader WebGL;
// no background networking), a fresh profile each run.
std::string run_chromium(const std::string& browser, const fs::path& profile, const std::string& args,
                         const std::string& url) {
  const std::string cmd = browser +
                          " --headless --no-sandbox --disable-gpu --use-angle=swiftshader --enable-unsafe-swiftshader"
                          " --disable-quic --no-first-run --disable-background-networking --disable-component-update"
                          " --disable-sync --enable-logging=stderr --v=0 --window-size=1000,700"
                          " --virtual-time-budget=4000 --user-data-dir=" +
                          profile.string() + " " + args + " '" + url + "' 2>&1";
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

// Pixel statistics of the 3D viewport (between the header and the footer of the page).
struct Pixels {
  double not_background = 0, warm = 0, body_blue = 0;
};
Pixels viewport_pixels(const Image& im) {
  Pixels px;
  std::size_t n = 0;
  for (int y = 90; y < im.height - 90; ++y)
    for (int x = 0; x < im.width; ++x) {
      const std::uint8_t* p = im.at(x, y);
      const int r = p[0], g = p[1], b = p[2];
      ++n;
      // Background #1d2129.
      if (std::abs(r - 0x1d) + std::abs(g - 0x21) + std::abs(b - 0x29) > 24) px.not_background += 1;
      if (r > 120 && g > 90 && r > b + 50) px.warm += 1;       // the target (sofa, tan)
      if (b > 150 && b > r + 60 && g > 80) px.body_blue += 1;  // sample 0's body (#4c9be8)
    }
  px.not_background /= static_cast<double>(n);
  px.warm /= static_cast<double>(n);
  px.body_blue /= static_cast<double>(n);
  return px;
}

TEST(View, PageIsSelfContainedAndDrawsTheSceneInHeadlessChromium) {
  test::TempDir dir;
  const fs::path out = dir / "out";
  const std::string scene = (test::source_dir() / "examples/cluttered_room/scene.json").string();
  test::CliRun r = test::run_waymark("generate " + scene + " -o " + out.string() + " --models " +
                                     (test::source_dir() / "models").string() + " --samples 2 --steps 4 -q");
  ASSERT_EQ(r.rc, 0) << r.out;
  r = test::run_waymark("view " + out.string() + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  const fs::path page = out / "view.html";
  ASSERT_TRUE(fs::exists(page));
  EXPECT_EQ(nlohmann::json::parse(r.out)["page"].get<std::string>(), page.string());
  const std::string html = test::read_text(page);
  // Self-contained: two inline scripts (data, code), nothing loaded from elsewhere.
  std::size_t scripts = 0;
  for (std::size_t p = 0; (p = html.find("<script", p)) != std::string::npos; ++p) ++scripts;
  EXPECT_EQ(scripts, 2u);
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_NE(html.find("\"sofa\""), std::string::npos);

  const std::string browser = chromium();
  if (browser.empty()) GTEST_SKIP() << "no chromium here (scripts/install-deps.sh installs Debian's chromium)";
  const std::string url = "file://" + page.string();

  // The page marks <body> with data-status="ok" after its first frame, data-errors with any
  // script error, console.error or unhandled rejection.
  const std::string dom = run_chromium(browser, dir / "profile1", "--dump-dom", url + "#paused");
  EXPECT_NE(dom.find("data-status=\"ok\""), std::string::npos) << dom.substr(0, 4000);
  EXPECT_EQ(dom.find("data-errors"), std::string::npos) << dom.substr(0, 4000);
  EXPECT_EQ(dom.find("Uncaught"), std::string::npos) << dom.substr(0, 4000);

  // Screenshots at two frames of sample 0: the scene and the body are drawn, and the body
  // moves between them.
  const fs::path shot_a = dir / "a.png", shot_b = dir / "b.png";
  run_chromium(browser, dir / "profile2", "--screenshot=" + shot_a.string(), url + "#frame=0&paused");
  run_chromium(browser, dir / "profile3", "--screenshot=" + shot_b.string(), url + "#frame=400&paused");
  const Image a = read_png(shot_a), b = read_png(shot_b);
  ASSERT_EQ(a.width, 1000);
  ASSERT_EQ(a.height, 700);
  ASSERT_EQ(b.width, 1000);
  const Pixels pa = viewport_pixels(a);
  EXPECT_GT(pa.not_background, 0.06) << "the canvas is (nearly) blank";
  EXPECT_GT(pa.warm, 0.005) << "the target object is not drawn";
  EXPECT_GT(pa.body_blue, 0.0003) << "the body is not drawn";
  std::size_t changed = 0;
  for (int y = 90; y < a.height - 90; ++y)
    for (int x = 0; x < a.width; ++x)
      if (std::memcmp(a.at(x, y), b.at(x, y), 3) != 0) ++changed;
  EXPECT_GT(changed, 200u) << "frames 0 and 400 look the same";
}

// --format gltf writes .glb files (and no BVH) that the Khronos glTF validator (npm
// gltf-validator, installed with the viewer's packages) accepts without errors or warnings.
TEST(View, GltfFormatPassesTheKhronosValidator) {
  test::TempDir dir;
  const fs::path out = dir / "out";
  const std::string scene = (test::source_dir() / "examples/armchair/scene.json").string();
  test::CliRun r =
      test::run_waymark("generate " + scene + " -o " + out.string() + " --models " +
                        (test::source_dir() / "models").string() + " --samples 2 --steps 4 --format gltf -q");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_FALSE(fs::exists(out / "sample_000.bvh"));
  ASSERT_TRUE(fs::exists(out / "sample_000.glb"));
  ASSERT_TRUE(fs::exists(out / "sample_001.glb"));
  const fs::path validator = test::source_dir() / "viewer/validate-gltf.mjs";
  ASSERT_TRUE(fs::exists(test::source_dir() / "viewer/node_modules/gltf-validator")) << "npm ci in viewer/ first";
  const std::string cmd = "node " + validator.string() + " " + (out / "sample_000.glb").string() + " " +
                          (out / "sample_001.glb").string() + " 2>&1";
  std::string text;
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) text.append(buf, n);
  const int status = pclose(p);
  EXPECT_EQ(WEXITSTATUS(status), 0) << text;
  std::istringstream lines(text);
  int files = 0;
  for (std::string line; std::getline(lines, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_EQ(j["errors"].get<int>(), 0) << line;
    EXPECT_EQ(j["warnings"].get<int>(), 0) << line;
    ++files;
  }
  EXPECT_EQ(files, 2);
}

// The page shows big objects simplified (OpenMesh quadric decimation) to --max-triangles and
// says so; the report's checks were made on the exact mesh.
TEST(View, BigObjectsAreSimplifiedForDisplayOnly) {
  test::TempDir dir;
  const fs::path out = dir / "out";
  const std::string scene = (test::source_dir() / "examples/cluttered_room/scene.json").string();
  ASSERT_EQ(test::run_waymark("generate " + scene + " -o " + out.string() + " --models " +
                              (test::source_dir() / "models").string() + " --steps 2 -q")
                .rc,
            0);
  ASSERT_EQ(test::run_waymark("view " + out.string() + " -o " + (dir / "full.html").string()).rc, 0);
  ASSERT_EQ(test::run_waymark("view " + out.string() + " -o " + (dir / "small.html").string() + " --max-triangles 1000").rc,
            0);
  auto data = [](const std::string& html) {
    const std::string open = "<script id=\"waymark-data\" type=\"application/json\">";
    const std::size_t a = html.find(open) + open.size(), b = html.find("</script>", a);
    return nlohmann::json::parse(html.substr(a, b - a));
  };
  const auto full = data(test::read_text(dir / "full.html")), small = data(test::read_text(dir / "small.html"));
  const auto& sofa_full = full["scene"]["objects"][0];
  const auto& sofa_small = small["scene"]["objects"][0];
  ASSERT_EQ(sofa_small["name"], "sofa");
  EXPECT_EQ(sofa_full["triangles"].get<int>(), 8004);
  EXPECT_EQ(sofa_full["shown_triangles"].get<int>(), 8004);  // within the default budget
  EXPECT_EQ(sofa_small["triangles"].get<int>(), 8004);
  EXPECT_LE(sofa_small["shown_triangles"].get<int>(), 1000);
  EXPECT_GT(sofa_small["shown_triangles"].get<int>(), 500);
  EXPECT_EQ(sofa_small["indices"].size(), 3 * sofa_small["shown_triangles"].get<std::size_t>());
  // Small objects stay as they are.
  EXPECT_EQ(small["scene"]["objects"][1]["indices"], full["scene"]["objects"][1]["indices"]);
  EXPECT_LT(test::read_text(dir / "small.html").size(), test::read_text(dir / "full.html").size());
}

TEST(View, MissingOrForeignFoldersAreClearErrors) {
  test::TempDir dir;
  test::CliRun r = test::run_waymark("view " + (dir / "nothing").string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("report.json"), std::string::npos) << r.out;
  test::write_text(dir / "report.json", "{\"waymark_report\": 1, \"command\": \"check\"}");
  r = test::run_waymark("view " + dir.path().string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("not a report of 'waymark generate'"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "view.html"));
  test::write_text(dir / "report.json", "{\"waymark_report\": 1, \"command\": ");
  r = test::run_waymark("view " + dir.path().string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("malformed JSON"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace waymark
