// Fuzz harness: case files (parse_case: JSON to a CaseConfig, bounds included; case_to_json of
// what it accepts, as `dem run` writes config.resolved.json).
#include "case_config.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto doc = gs::fuzz::json_of(data, size);
  if (!doc) return 0;
  return gs::fuzz::guarded([&] {
    const gs::CaseConfig c = gs::parse_case(*doc, "fuzz/case.json");
    (void)gs::case_to_json(c).dump();
  });
}
