// Fuzz harness: study files (parse_study: the matrix expanded and every case validated).
#include "fuzz_input.hpp"
#include "study.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto doc = gs::fuzz::json_of(data, size);
  if (!doc) return 0;
  return gs::fuzz::guarded([&] { gs::parse_study(*doc, "fuzz/study.json"); });
}
