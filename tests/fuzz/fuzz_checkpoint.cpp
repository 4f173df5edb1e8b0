// Fuzz harness: the checkpoint reader, from an HDF5 file image in memory (the core driver): what
// a case reads from checkpoint.h5 (its run record, the engine state restored into a Simulation)
// and from a specimen cache file (its key and report, the particles), nothing run.
#include "checkpoint.hpp"
#include "fuzz_input.hpp"
#include "h5file.hpp"

namespace {

void restore(const gs::H5File& f, const std::string& group) {
  gs::Simulation sim(gs::EngineParams{}, gs::load_particles(f, group), gs::load_walls(f, group));
  gs::restore_simulation(f, group, sim);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return gs::fuzz::guarded([&] {
    const gs::H5File f("fuzz/checkpoint.h5", data, size);
    if (f.exists("/specimen")) {  // a specimen cache file
      (void)f.attr_string("/", "key");
      (void)f.attr_json("/", "report");
      (void)gs::load_particles(f, "/specimen");
      return;
    }
    (void)f.attr_string("/", "config_hash");
    (void)f.attr_string("/", "stage");
    (void)f.read_int64("/run_int");
    (void)f.read_doubles("/run_double");
    (void)f.attr_json("/", "stages");
    (void)f.attr_json("/", "consolidated");
    restore(f, "/state");
  });
}
