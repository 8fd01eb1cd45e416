#include "diffusion/model_io.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "diffusion/rng.h"

namespace waymark::model_io {

namespace {
std::string shape_text(const std::vector<std::int64_t>& s) {
  std::string o = "[";
  for (std::size_t i = 0; i < s.size(); ++i) o += (i ? ", " : "") + std::to_string(s[i]);
  return o + "]";
}
std::size_t numel(const std::vector<std::int64_t>& shape) {
  std::size_t n = 1;
  for (auto s : shape) n *= static_cast<std::size_t>(s);
  return n;
}
}  // namespace

void activate(RowMatrix& x, Activation a) {
  if (a == Activation::Elu)
    elu_inplace(x);
  else
    silu_inplace(x);
}

RowMatrix Reader::tensor(const std::string& name, const std::vector<std::int64_t>& shape) {
  used_.push_back(name);
  const Tensor& t = file_.at(name, source_);
  if (t.shape != shape)
    throw Error(source_ + ": tensor \"" + name + "\" has shape " + shape_text(t.shape) + ", the architecture needs " +
                shape_text(shape));
  const std::vector<float> v = t.to_float();
  for (float x : v)
    if (!std::isfinite(x)) throw Error(source_ + ": tensor \"" + name + "\" contains NaN or infinity");
  const std::int64_t cols = shape.size() == 1 ? 1 : shape.back();
  RowMatrix m(static_cast<Eigen::Index>(static_cast<std::int64_t>(v.size()) / cols), cols);
  std::copy(v.begin(), v.end(), m.data());
  return m;
}

Linear Reader::linear(const std::string& p, int out, int in) {
  return {tensor(p + ".weight", {out, in}), tensor(p + ".bias", {out}).col(0)};
}

LayerNorm Reader::norm(const std::string& p, int d) {
  return {tensor(p + ".weight", {d}).col(0), tensor(p + ".bias", {d}).col(0)};
}

void Reader::reject_unexpected() const {
  for (const auto& [name, t] : file_.tensors)
    if (std::find(used_.begin(), used_.end(), name) == used_.end())
      throw Error(source_ + ": unexpected tensor \"" + name + "\" for this architecture");
}

void Reader::metadata(int dim, Normalization& norm, std::map<std::string, std::string>& extra) const {
  for (const auto& [k, v] : file_.metadata) {
    if (k == "waymark_normalization")
      norm = parse_normalization(v, dim, source_);
    else if (k != "waymark_model")
      extra[k] = v;
  }
}

void Writer::tensor(const std::string& name, const float* data, std::vector<std::int64_t> shape) {
  const std::vector<float> v(data, data + numel(shape));
  file_.tensors[name] = f16_ ? make_f16(v, std::move(shape)) : make_f32(v, std::move(shape));
}

void Writer::linear(const std::string& p, const Linear& l) {
  tensor(p + ".weight", l.weight.data(), {l.weight.rows(), l.weight.cols()});
  tensor(p + ".bias", l.bias.data(), {l.bias.size()});
}

void Writer::norm(const std::string& p, const LayerNorm& n) {
  tensor(p + ".weight", n.weight.data(), {n.weight.size()});
  tensor(p + ".bias", n.bias.data(), {n.bias.size()});
}

void Writer::metadata(const Normalization& norm, const std::map<std::string, std::string>& extra) {
  for (const auto& [k, v] : extra) file_.metadata[k] = v;
  if (!norm.empty()) file_.metadata["waymark_normalization"] = normalization_json(norm);
}

void RandomWriter::tensor(const std::string& name, std::vector<std::int64_t> shape, double scale) {
  std::vector<float> v(numel(shape));
  ++stream_;
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(scale * counter_normal(seed_, stream_, i));
  file_.tensors[name] = make_f32(v, std::move(shape));
}

void RandomWriter::linear(const std::string& p, int out, int in) {
  tensor(p + ".weight", {out, in}, 1.0 / std::sqrt(static_cast<double>(in)));
  tensor(p + ".bias", {out}, 0.02);
}

void RandomWriter::norm(const std::string& p, int d) {
  file_.tensors[p + ".weight"] = make_f32(std::vector<float>(static_cast<std::size_t>(d), 1.0f), {d});
  tensor(p + ".bias", {d}, 0.02);
}

}  // namespace waymark::model_io
