#include "core/safetensors.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.h"

namespace waymark {
using nlohmann::json;

const char* dtype_name(DType d) {
  switch (d) {
    case DType::F32:
      return "F32";
    case DType::F16:
      return "F16";
    case DType::I32:
      return "I32";
    case DType::I64:
      return "I64";
    case DType::U8:
      return "U8";
  }
  return "?";
}

std::size_t dtype_size(DType d) {
  switch (d) {
    case DType::F32:
      return 4;
    case DType::F16:
      return 2;
    case DType::I32:
      return 4;
    case DType::I64:
      return 8;
    case DType::U8:
      return 1;
  }
  return 1;
}

std::size_t Tensor::numel() const {
  std::size_t n = 1;
  for (auto s : shape) n *= static_cast<std::size_t>(s);
  return n;
}

std::uint16_t float_to_half(float f) {
  std::uint32_t x;
  std::memcpy(&x, &f, 4);
  const std::uint32_t sign = (x >> 16) & 0x8000u;
  std::uint32_t mant = x & 0x7fffffu;
  int exp = static_cast<int>((x >> 23) & 0xffu);
  if (exp == 255) return static_cast<std::uint16_t>(sign | 0x7c00u | (mant ? 0x200u : 0u));  // inf / nan
  exp = exp - 127 + 15;
  if (exp >= 31) return static_cast<std::uint16_t>(sign | 0x7c00u);  // overflow -> inf
  if (exp <= 0) {
    if (exp < -10) return static_cast<std::uint16_t>(sign);  // underflow -> 0
    mant |= 0x800000u;
    const int shift = 14 - exp;
    std::uint32_t h = mant >> shift;
    const std::uint32_t rem = mant & ((1u << shift) - 1), half = 1u << (shift - 1);
    if (rem > half || (rem == half && (h & 1u))) ++h;
    return static_cast<std::uint16_t>(sign | h);
  }
  std::uint32_t h = (static_cast<std::uint32_t>(exp) << 10) | (mant >> 13);
  const std::uint32_t rem = mant & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h;  // may carry into the exponent: correct
  return static_cast<std::uint16_t>(sign | h);
}

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = (h & 0x8000u) << 16;
  std::uint32_t exp = (h >> 10) & 0x1fu, mant = h & 0x3ffu, x;
  if (exp == 0) {
    if (mant == 0) {
      x = sign;
    } else {
      exp = 127 - 15 + 1;
      while (!(mant & 0x400u)) {
        mant <<= 1;
        --exp;
      }
      mant &= 0x3ffu;
      x = sign | (exp << 23) | (mant << 13);
    }
  } else if (exp == 31) {
    x = sign | 0x7f800000u | (mant << 13);
  } else {
    x = sign | ((exp + 127 - 15) << 23) | (mant << 13);
  }
  float f;
  std::memcpy(&f, &x, 4);
  return f;
}

namespace {
// Little-endian hosts only (x86-64, arm64): checked once.
bool little_endian() {
  const std::uint16_t one = 1;
  std::uint8_t b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}
template <typename T>
Tensor make(const std::vector<T>& v, std::vector<std::int64_t> shape, DType d) {
  Tensor t;
  t.dtype = d;
  t.shape = std::move(shape);
  if (t.numel() != v.size()) throw Error("tensor shape does not match its value count");
  t.data.resize(v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(t.data.data(), v.data(), t.data.size());
  return t;
}
}  // namespace

Tensor make_f32(const std::vector<float>& v, std::vector<std::int64_t> shape) {
  return make(v, std::move(shape), DType::F32);
}
Tensor make_i32(const std::vector<std::int32_t>& v, std::vector<std::int64_t> shape) {
  return make(v, std::move(shape), DType::I32);
}
Tensor make_f16(const std::vector<float>& v, std::vector<std::int64_t> shape) {
  std::vector<std::uint16_t> h(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) h[i] = float_to_half(v[i]);
  return make(h, std::move(shape), DType::F16);
}

std::vector<float> Tensor::to_float() const {
  const std::size_t n = numel();
  std::vector<float> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = data.data() + i * dtype_size(dtype);
    switch (dtype) {
      case DType::F32:
        std::memcpy(&out[i], p, 4);
        break;
      case DType::F16: {
        std::uint16_t h;
        std::memcpy(&h, p, 2);
        out[i] = half_to_float(h);
        break;
      }
      case DType::I32: {
        std::int32_t v;
        std::memcpy(&v, p, 4);
        out[i] = static_cast<float>(v);
        break;
      }
      case DType::I64: {
        std::int64_t v;
        std::memcpy(&v, p, 8);
        out[i] = static_cast<float>(v);
        break;
      }
      case DType::U8:
        out[i] = p[0];
        break;
    }
  }
  return out;
}

std::vector<std::int64_t> Tensor::to_int() const {
  const std::size_t n = numel();
  std::vector<std::int64_t> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = data.data() + i * dtype_size(dtype);
    switch (dtype) {
      case DType::I32: {
        std::int32_t v;
        std::memcpy(&v, p, 4);
        out[i] = v;
        break;
      }
      case DType::I64:
        std::memcpy(&out[i], p, 8);
        break;
      case DType::U8:
        out[i] = p[0];
        break;
      default:
        throw Error("tensor is not an integer tensor");
    }
  }
  return out;
}

const Tensor& SafetensorsFile::at(const std::string& name, const std::string& source) const {
  auto it = tensors.find(name);
  if (it == tensors.end()) throw Error(source + ": tensor \"" + name + "\" is missing");
  return it->second;
}

std::string serialize_safetensors(const SafetensorsFile& file) {
  if (!little_endian()) throw Error("safetensors: big-endian hosts are not supported");
  json header = json::object();
  std::size_t offset = 0;
  for (const auto& [name, t] : file.tensors) {
    if (t.data.size() != t.numel() * dtype_size(t.dtype))
      throw Error("safetensors: tensor \"" + name + "\" has " + std::to_string(t.data.size()) + " bytes for its shape");
    header[name] = {
        {"dtype", dtype_name(t.dtype)}, {"shape", t.shape}, {"data_offsets", {offset, offset + t.data.size()}}};
    offset += t.data.size();
  }
  if (!file.metadata.empty()) header["__metadata__"] = file.metadata;
  std::string h = header.dump();
  while (h.size() % 8) h += ' ';  // align the data (the format allows trailing spaces)
  std::string out;
  out.reserve(8 + h.size() + offset);
  std::uint64_t n = h.size();
  for (int i = 0; i < 8; ++i) out += static_cast<char>((n >> (8 * i)) & 0xffu);
  out += h;
  for (const auto& [name, t] : file.tensors) out.append(reinterpret_cast<const char*>(t.data.data()), t.data.size());
  return out;
}

SafetensorsFile parse_safetensors(const std::string& bytes, const std::string& source) {
  if (bytes.size() < 8) throw Error(source + ": not a safetensors file (shorter than its 8-byte header length)");
  std::uint64_t n = 0;
  for (int i = 0; i < 8; ++i)
    n |= static_cast<std::uint64_t>(static_cast<std::uint8_t>(bytes[static_cast<std::size_t>(i)])) << (8 * i);
  if (n > bytes.size() - 8 || n > (100u << 20))
    throw Error(source + ": header length " + std::to_string(n) + " exceeds the file (" + std::to_string(bytes.size()) +
                " bytes): truncated or not a safetensors file");
  json header;
  try {
    header = json::parse(bytes.begin() + 8, bytes.begin() + 8 + static_cast<long>(n));
  } catch (const json::exception& e) {
    throw Error(source + ": malformed safetensors header: " + e.what());
  }
  if (!header.is_object()) throw Error(source + ": safetensors header is not a JSON object");
  SafetensorsFile f;
  const std::size_t data_start = 8 + n, data_size = bytes.size() - data_start;
  for (auto it = header.begin(); it != header.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it.value().is_object()) throw Error(source + ": __metadata__ must be an object of strings");
      for (auto m = it.value().begin(); m != it.value().end(); ++m) {
        if (!m.value().is_string()) throw Error(source + ": __metadata__." + m.key() + " must be a string");
        f.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const json& e = it.value();
    const std::string where = source + ": tensor \"" + it.key() + "\"";
    if (!e.is_object() || !e.contains("dtype") || !e.contains("shape") || !e.contains("data_offsets"))
      throw Error(where + ": needs dtype, shape and data_offsets");
    Tensor t;
    const std::string d = e["dtype"].is_string() ? e["dtype"].get<std::string>() : "";
    if (d == "F32")
      t.dtype = DType::F32;
    else if (d == "F16")
      t.dtype = DType::F16;
    else if (d == "I32")
      t.dtype = DType::I32;
    else if (d == "I64")
      t.dtype = DType::I64;
    else if (d == "U8")
      t.dtype = DType::U8;
    else
      throw Error(where + ": unsupported dtype \"" + d + "\"");
    if (!e["shape"].is_array()) throw Error(where + ": shape must be an array");
    std::size_t numel = 1;
    for (const auto& s : e["shape"]) {
      if (!s.is_number_integer() || s.get<long long>() < 0) throw Error(where + ": bad shape");
      t.shape.push_back(s.get<std::int64_t>());
      numel *= static_cast<std::size_t>(s.get<std::int64_t>());
      if (numel > (std::size_t(1) << 40)) throw Error(where + ": shape too large");
    }
    const json& off = e["data_offsets"];
    if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() || !off[1].is_number_unsigned())
      throw Error(where + ": data_offsets must be [begin, end]");
    const std::uint64_t b = off[0].get<std::uint64_t>(), en = off[1].get<std::uint64_t>();
    if (b > en || en > data_size)
      throw Error(where + ": data [" + std::to_string(b) + ", " + std::to_string(en) + ") lies outside the " +
                  std::to_string(data_size) + " data bytes (truncated file?)");
    if (en - b != numel * dtype_size(t.dtype))
      throw Error(where + ": " + std::to_string(en - b) + " bytes do not match shape × " + d);
    t.data.assign(bytes.begin() + static_cast<long>(data_start + b),
                  bytes.begin() + static_cast<long>(data_start + en));
    f.tensors.emplace(it.key(), std::move(t));
  }
  return f;
}

SafetensorsFile read_safetensors(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_safetensors(ss.str(), path.string());
}

}  // namespace waymark
