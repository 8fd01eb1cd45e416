// Fuzzes the BVH reader: parsing any text, then mapping it to the 22-joint clip (both the
// automatic unit guess and a fixed unit) and running forward kinematics on the result.
#include <cstdint>
#include <string>

#include "core/error.h"
#include "motion/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const waymark::BvhFile file = waymark::parse_bvh_text(text, "fuzz.bvh");
    for (const auto units : {waymark::LengthUnit::Auto, waymark::LengthUnit::Centimetres}) {
      try {
        waymark::BvhImportOptions o;
        o.units = units;
        const waymark::BvhImport imp = waymark::bvh_to_clip(file, "fuzz.bvh", o);
        if (!imp.clip.frames.empty()) (void)waymark::forward_kinematics(imp.clip.skeleton, imp.clip.frames.front());
      } catch (const waymark::Error&) {
      }
    }
  } catch (const waymark::Error&) {
  }
  return 0;
}
