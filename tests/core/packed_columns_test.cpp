// Packed columns (core/packed_columns.h): every value back within half a quantization step,
// constant columns exact, the same bytes for the same input, and clear errors for tensors
// that do not fit together.
#include "core/packed_columns.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/error.h"

namespace waymark {
namespace {

TEST(PackedColumns, ValuesComeBackWithinHalfAStepOfTheirColumn) {
  const std::int64_t rows = 500, cols = 4;
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  std::vector<float> v(static_cast<std::size_t>(rows * cols));
  for (std::int64_t r = 0; r < rows; ++r) {
    v[static_cast<std::size_t>(r * cols + 0)] = std::sin(r * 0.05f) * 2.0f;      // smooth, like motion
    v[static_cast<std::size_t>(r * cols + 1)] = noise(rng) * 100.0f;             // wide and rough
    v[static_cast<std::size_t>(r * cols + 2)] = 0.25f;                           // constant
    v[static_cast<std::size_t>(r * cols + 3)] = r % 7 == 0 ? -1e-3f : 3e-3f;     // tiny range
  }
  SafetensorsFile f;
  put_packed_columns(f, "pose", v, rows, cols);
  EXPECT_TRUE(has_packed_columns(f, "pose"));
  EXPECT_FALSE(has_packed_columns(f, "state"));
  EXPECT_EQ(f.at("pose.packed", "t").dtype, DType::U8);
  EXPECT_EQ(f.at("pose.packed", "t").shape, (std::vector<std::int64_t>{2, cols, rows}));
  // Through the file format and back.
  const SafetensorsFile g = parse_safetensors(serialize_safetensors(f), "t");
  std::int64_t r2 = 0, c2 = 0;
  const std::vector<float> back = read_packed_columns(g, "pose", "t", r2, c2);
  ASSERT_EQ(r2, rows);
  ASSERT_EQ(c2, cols);
  for (std::int64_t c = 0; c < cols; ++c) {
    float mn = 1e30f, mx = -1e30f, worst = 0;
    for (std::int64_t r = 0; r < rows; ++r) {
      const auto i = static_cast<std::size_t>(r * cols + c);
      mn = std::min(mn, v[i]);
      mx = std::max(mx, v[i]);
      worst = std::max(worst, std::abs(back[i] - v[i]));
    }
    const double half_step = (static_cast<double>(mx) - mn) / 65535.0 / 2.0;
    EXPECT_LE(worst, half_step * 1.01 + 1e-7 * std::max(std::abs(mn), std::abs(mx))) << "column " << c;
    if (c == 2) {
      EXPECT_EQ(worst, 0.0f);
    }
  }
  SafetensorsFile again;
  put_packed_columns(again, "pose", v, rows, cols);
  EXPECT_EQ(serialize_safetensors(again), serialize_safetensors(f));
}

TEST(PackedColumns, TensorsThatDoNotFitTogetherAreErrorsNamingTheFile) {
  std::vector<float> v(12, 1.0f);
  SafetensorsFile f;
  EXPECT_THROW(put_packed_columns(f, "x", v, 5, 3), Error);  // 12 values are not 5 x 3
  v[3] = std::nanf("");
  EXPECT_THROW(put_packed_columns(f, "x", v, 4, 3), Error);
  v[3] = 1.0f;
  put_packed_columns(f, "x", v, 4, 3);
  f.tensors["x.lo"] = make_f32({0.0f, 0.0f}, {2});  // 2 columns of lo, 3 of planes
  std::int64_t r = 0, c = 0;
  try {
    (void)read_packed_columns(f, "x", "features/frames.safetensors", r, c);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("features/frames.safetensors"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("x.packed"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace waymark
