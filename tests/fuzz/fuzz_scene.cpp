// Fuzz harness: scene files (parse_scene: JSON to engine inputs, bounds included).
#include "fuzz_input.hpp"
#include "scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto doc = gs::fuzz::json_of(data, size);
  if (!doc) return 0;
  return gs::fuzz::guarded([&] { gs::parse_scene(*doc, "fuzz/scene.json"); });
}
