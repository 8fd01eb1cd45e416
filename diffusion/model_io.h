#pragma once
// Internal to diffusion/: reading and writing the tensors and metadata of model files, shared
// by StageNetwork (model.cpp) and PartVqVae (vq.cpp), and the activation switch.
#include <map>
#include <string>
#include <vector>

#include "core/safetensors.h"
#include "diffusion/model.h"

namespace waymark::model_io {

void activate(RowMatrix& x, Activation a);

// Reads tensors with the shapes an architecture implies; every error names the file and the
// tensor. Remembers what was read so unexpected tensors can be refused.
class Reader {
 public:
  Reader(const SafetensorsFile& file, const std::string& source) : file_(file), source_(source) {}
  // A tensor of exactly `shape` as a matrix: [n] -> n × 1; otherwise (numel / last) × last.
  // NaN or infinity is an error.
  RowMatrix tensor(const std::string& name, const std::vector<std::int64_t>& shape);
  Linear linear(const std::string& prefix, int out, int in);
  LayerNorm norm(const std::string& prefix, int dim);
  // Throws for a tensor no read asked for.
  void reject_unexpected() const;
  // `waymark_normalization` (of `dim` outputs) and every other entry but `waymark_model`.
  void metadata(int dim, Normalization& norm, std::map<std::string, std::string>& extra) const;

 private:
  const SafetensorsFile& file_;
  const std::string& source_;
  std::vector<std::string> used_;
};

// Writes tensors (F32 or F16) under their names.
class Writer {
 public:
  Writer(SafetensorsFile& file, bool f16) : file_(file), f16_(f16) {}
  void tensor(const std::string& name, const float* data, std::vector<std::int64_t> shape);
  void linear(const std::string& prefix, const Linear& l);
  void norm(const std::string& prefix, const LayerNorm& n);
  void metadata(const Normalization& norm, const std::map<std::string, std::string>& extra);

 private:
  SafetensorsFile& file_;
  bool f16_;
};

// Random F32 tensors from the counter-based generator (one stream per tensor, in call order).
class RandomWriter {
 public:
  RandomWriter(SafetensorsFile& file, std::uint64_t seed) : file_(file), seed_(seed) {}
  void tensor(const std::string& name, std::vector<std::int64_t> shape, double scale);
  void linear(const std::string& prefix, int out, int in);  // weight N(0, 1/in), bias N(0, 0.02²)
  void norm(const std::string& prefix, int dim);            // weight 1, bias N(0, 0.02²)

 private:
  SafetensorsFile& file_;
  std::uint64_t seed_, stream_ = 0;
};

}  // namespace waymark::model_io
