#pragma once
// Safetensors files (the public format): 8-byte little-endian header length N, N bytes of
// JSON (tensor name -> {dtype, shape, data_offsets}, plus "__metadata__": string -> string),
// then the raw little-endian data. Supported dtypes: F32, F16, I32, I64, U8. Nothing in the
// format executes code. Reading checks every offset against the file size, so a truncated
// or inconsistent file is an Error naming the file and the tensor.
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace waymark {

enum class DType { F32, F16, I32, I64, U8 };
const char* dtype_name(DType d);
std::size_t dtype_size(DType d);

struct Tensor {
  DType dtype = DType::F32;
  std::vector<std::int64_t> shape;
  std::vector<std::uint8_t> data;  // little-endian bytes

  std::size_t numel() const;
  // Values as float (F32, F16, I32, I64, U8 converted).
  std::vector<float> to_float() const;
  std::vector<std::int64_t> to_int() const;
};

Tensor make_f32(const std::vector<float>& values, std::vector<std::int64_t> shape);
// Stores as IEEE half precision (round to nearest even).
Tensor make_f16(const std::vector<float>& values, std::vector<std::int64_t> shape);
Tensor make_i32(const std::vector<std::int32_t>& values, std::vector<std::int64_t> shape);

struct SafetensorsFile {
  std::map<std::string, Tensor> tensors;  // sorted by name
  std::map<std::string, std::string> metadata;

  const Tensor& at(const std::string& name, const std::string& source) const;
};

// Bytes of the file; the header is deterministic (sorted names, compact JSON), so the same
// tensors give the same bytes.
std::string serialize_safetensors(const SafetensorsFile& file);
SafetensorsFile parse_safetensors(const std::string& bytes, const std::string& source);
SafetensorsFile read_safetensors(const std::filesystem::path& path);

std::uint16_t float_to_half(float f);
float half_to_float(std::uint16_t h);

}  // namespace waymark
