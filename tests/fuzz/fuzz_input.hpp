#pragma once
// What every fuzz harness shares: the bytes are a JSON document (as load_json_file reads a file)
// or an HDF5 file image, parsed without running anything. An InputError (and its DamagedFile) is
// the expected answer to bad input; any other exception escaping a parser is a finding (bad input
// must be an InputError, exit code 2), so it ends the process like a crash.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <optional>

#include <nlohmann/json.hpp>

#include "json_input.hpp"

namespace gs::fuzz {

/// The document, or nothing if the bytes are not JSON (load_json_file: an InputError).
inline std::optional<nlohmann::json> json_of(const std::uint8_t* data, std::size_t size) {
  try {
    return nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

/// Runs `parse`; InputError is fine, anything else aborts with its message.
template <class F>
int guarded(F&& parse) {
  try {
    parse();
  } catch (const InputError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: not an InputError: %s\n", e.what());
    std::abort();
  }
  return 0;
}

}  // namespace gs::fuzz
