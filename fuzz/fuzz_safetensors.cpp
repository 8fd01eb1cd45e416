// Fuzzes the safetensors reader: any bytes as a model file; every tensor it accepts is
// converted to float and integer values (the F16/I64 decoders and the shape arithmetic).
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const waymark::SafetensorsFile f = waymark::parse_safetensors(bytes, "fuzz.safetensors");
    for (const auto& [name, t] : f.tensors) {
      (void)t.to_float();
      (void)t.to_int();
    }
  } catch (const waymark::Error&) {
  }
  return 0;
}
