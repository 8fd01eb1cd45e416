#include "core/packed_columns.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/error.h"

namespace waymark {

void put_packed_columns(SafetensorsFile& f, const std::string& name, const std::vector<float>& v, std::int64_t rows,
                        std::int64_t cols) {
  if (rows < 0 || cols <= 0 || static_cast<std::int64_t>(v.size()) != rows * cols)
    throw Error("packed columns " + name + ": " + std::to_string(v.size()) + " values are not " +
                std::to_string(rows) + " x " + std::to_string(cols));
  std::vector<float> lo(static_cast<std::size_t>(cols)), step(static_cast<std::size_t>(cols));
  Tensor planes;
  planes.dtype = DType::U8;
  planes.shape = {2, cols, rows};
  planes.data.resize(static_cast<std::size_t>(2 * cols * rows));
  std::uint8_t* low = planes.data.data();
  std::uint8_t* high = low + cols * rows;
  for (std::int64_t c = 0; c < cols; ++c) {
    float mn = rows ? v[static_cast<std::size_t>(c)] : 0.0f, mx = mn;
    for (std::int64_t r = 0; r < rows; ++r) {
      const float x = v[static_cast<std::size_t>(r * cols + c)];
      if (!std::isfinite(x)) throw Error("packed columns " + name + ": a value is not finite");
      mn = std::min(mn, x);
      mx = std::max(mx, x);
    }
    // The stored (F32) lo and step are the ones quantized against, so decoding matches.
    lo[static_cast<std::size_t>(c)] = mn;
    const float s = mx > mn ? static_cast<float>((static_cast<double>(mx) - mn) / 65535.0) : 1.0f;
    step[static_cast<std::size_t>(c)] = s > 0 ? s : 1.0f;
    std::uint16_t prev = 0;
    for (std::int64_t r = 0; r < rows; ++r) {
      const double x = v[static_cast<std::size_t>(r * cols + c)];
      const double q = std::clamp(std::round((x - lo[static_cast<std::size_t>(c)]) / step[static_cast<std::size_t>(c)]),
                                  0.0, 65535.0);
      const auto qi = static_cast<std::uint16_t>(q);
      const auto d = static_cast<std::uint16_t>(qi - prev);
      prev = qi;
      low[c * rows + r] = static_cast<std::uint8_t>(d & 0xff);
      high[c * rows + r] = static_cast<std::uint8_t>(d >> 8);
    }
  }
  f.tensors[name + ".packed"] = std::move(planes);
  f.tensors[name + ".lo"] = make_f32(lo, {cols});
  f.tensors[name + ".step"] = make_f32(step, {cols});
}

void put_packed_tensor(SafetensorsFile& f, const std::string& name, const Tensor& t) {
  if (t.shape.empty()) throw Error("packed columns " + name + ": a scalar has no columns");
  const std::int64_t cols = t.shape.back();
  const std::int64_t rows = cols > 0 ? static_cast<std::int64_t>(t.numel()) / cols : 0;
  put_packed_columns(f, name, t.to_float(), rows, cols);
  Tensor shape;
  shape.dtype = DType::I64;
  shape.shape = {static_cast<std::int64_t>(t.shape.size())};
  shape.data.resize(t.shape.size() * sizeof(std::int64_t));
  for (std::size_t i = 0; i < t.shape.size(); ++i)
    for (std::size_t b = 0; b < sizeof(std::int64_t); ++b)
      shape.data[i * sizeof(std::int64_t) + b] = static_cast<std::uint8_t>((static_cast<std::uint64_t>(t.shape[i]) >> (8 * b)) & 0xff);
  f.tensors[name + ".shape"] = std::move(shape);
}

Tensor read_packed_tensor(const SafetensorsFile& f, const std::string& name, const std::string& source) {
  std::int64_t rows = 0, cols = 0;
  const std::vector<float> v = read_packed_columns(f, name, source, rows, cols);
  std::vector<std::int64_t> shape{rows, cols};
  if (f.tensors.count(name + ".shape")) {
    shape = f.at(name + ".shape", source).to_int();
    std::int64_t n = 1;
    for (std::int64_t d : shape) n = d < 0 ? -1 : n * d;
    if (shape.empty() || shape.back() != cols || n != rows * cols)
      throw Error(source + ": tensor " + name + ".shape does not match " + name + ".packed");
  }
  return make_f32(v, shape);
}

bool has_packed_columns(const SafetensorsFile& f, const std::string& name) {
  return f.tensors.count(name + ".packed") > 0;
}

std::vector<float> read_packed_columns(const SafetensorsFile& f, const std::string& name, const std::string& source,
                                       std::int64_t& rows, std::int64_t& cols) {
  const Tensor& planes = f.at(name + ".packed", source);
  const std::vector<float> lo = f.at(name + ".lo", source).to_float(), step = f.at(name + ".step", source).to_float();
  if (planes.dtype != DType::U8 || planes.shape.size() != 3 || planes.shape[0] != 2 ||
      planes.shape[1] != static_cast<std::int64_t>(lo.size()) || lo.size() != step.size())
    throw Error(source + ": tensor " + name + ".packed is not U8 [2, cols, rows] with " + name + ".lo and " + name +
                ".step of cols values");
  cols = planes.shape[1];
  rows = planes.shape[2];
  std::vector<float> out(static_cast<std::size_t>(rows * cols));
  const std::uint8_t* low = planes.data.data();
  const std::uint8_t* high = low + cols * rows;
  for (std::int64_t c = 0; c < cols; ++c) {
    std::uint16_t q = 0;
    const double l = lo[static_cast<std::size_t>(c)], s = step[static_cast<std::size_t>(c)];
    for (std::int64_t r = 0; r < rows; ++r) {
      q = static_cast<std::uint16_t>(q + (low[c * rows + r] | (high[c * rows + r] << 8)));
      out[static_cast<std::size_t>(r * cols + c)] = static_cast<float>(l + q * s);
    }
  }
  return out;
}

}  // namespace waymark
