// Writes the example furniture meshes of `examples/meshes/` (run from the repository root:
// `build/waymark-make-furniture examples/meshes`). Each piece is a set of axis-aligned boxes
// 2 mm apart, so every mesh is closed, outward oriented and free of self-intersections.
// Frame: metres, Y up, standing on y = 0, centred in x–z, front (where one sits) towards +z.
#include <array>
#include <cstdio>
#include <string>
#include <vector>

namespace {

struct Box {
  double x0, y0, z0, x1, y1, z1;
};

bool write_obj(const std::string& path, const std::string& name, const std::vector<Box>& boxes) {
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return false;
  std::fprintf(f, "# %s, made by waymark-make-furniture (examples/make_furniture.cpp)\n", name.c_str());
  std::fprintf(f, "o %s\n", name.c_str());
  for (const Box& b : boxes) {
    const double xs[2] = {b.x0, b.x1}, ys[2] = {b.y0, b.y1}, zs[2] = {b.z0, b.z1};
    for (int i = 0; i < 8; ++i) std::fprintf(f, "v %.4f %.4f %.4f\n", xs[i & 1], ys[(i >> 1) & 1], zs[(i >> 2) & 1]);
  }
  // Corner i = x bit 0, y bit 1, z bit 2. Counter-clockwise seen from outside.
  static const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (std::size_t b = 0; b < boxes.size(); ++b) {
    const int base = static_cast<int>(b) * 8 + 1;
    for (const auto& q : quads) {
      std::fprintf(f, "f %d %d %d\n", base + q[0], base + q[1], base + q[2]);
      std::fprintf(f, "f %d %d %d\n", base + q[0], base + q[2], base + q[3]);
    }
  }
  return std::fclose(f) == 0;
}

std::vector<Box> legs(double w, double d, double h, double t) {
  const double x = w / 2, z = d / 2;
  return {{-x, 0, -z, -x + t, h, -z + t},
          {x - t, 0, -z, x, h, -z + t},
          {-x, 0, z - t, -x + t, h, z},
          {x - t, 0, z - t, x, h, z}};
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: waymark-make-furniture OUT_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  const double g = 0.002;  // gap between parts
  bool ok = true;

  // Armchair 0.80 wide, 0.80 deep, seat 0.45, back 0.95, arms 0.65.
  ok &= write_obj(dir + "/armchair.obj", "armchair",
                  {{-0.28 + g, 0, -0.25 + g, 0.28 - g, 0.45, 0.40},  // seat block
                   {-0.40, 0, -0.40, 0.40, 0.95, -0.25},             // back
                   {-0.40, 0, -0.25 + g, -0.28, 0.65, 0.40},         // left arm
                   {0.28, 0, -0.25 + g, 0.40, 0.65, 0.40}});         // right arm
  // Bed 1.6 × 2.1 m, mattress top 0.55, headboard 1.0.
  ok &= write_obj(dir + "/bed.obj", "bed",
                  {{-0.80, 0, -0.95, 0.80, 0.30, 1.05},         // frame
                   {-0.78, 0.30 + g, -0.93, 0.78, 0.55, 1.03},  // mattress
                   {-0.80, 0, -1.05, 0.80, 1.00, -0.95 - g}});  // headboard
  // Table 1.2 × 0.8, top 0.75.
  {
    std::vector<Box> t = legs(1.2, 0.8, 0.72 - g, 0.06);
    t.push_back({-0.6, 0.72, -0.4, 0.6, 0.75, 0.4});
    ok &= write_obj(dir + "/table.obj", "table", t);
  }
  // Chair: seat 0.45 × 0.45 at 0.46, back to 0.90 at -z.
  {
    std::vector<Box> c = legs(0.45, 0.45, 0.43 - g, 0.04);
    c.push_back({-0.225, 0.43, -0.225, 0.225, 0.46, 0.225});
    c.push_back({-0.225, 0.46 + g, -0.225, 0.225, 0.90, -0.195});
    ok &= write_obj(dir + "/chair.obj", "chair", c);
  }
  // Boxes.
  ok &= write_obj(dir + "/box_small.obj", "box_small", {{-0.25, 0, -0.25, 0.25, 0.5, 0.25}});
  ok &= write_obj(dir + "/box_long.obj", "box_long", {{-0.4, 0, -0.3, 0.4, 0.6, 0.3}});
  // A shelf 2 m tall (blocks the whole walkable band).
  ok &= write_obj(dir + "/shelf.obj", "shelf", {{-0.5, 0, -0.2, 0.5, 2.0, 0.2}});
  if (!ok) {
    std::fprintf(stderr, "waymark-make-furniture: cannot write into %s\n", dir.c_str());
    return 1;
  }
  return 0;
}
