// The HDF5 layer and the checkpoint reader on good and damaged files: a state saved before its
// first step restores (the checkpoint at the end of preparation), a file image read from memory
// gives what the file gives, and damage of every kind is a DamagedFile naming the file.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "checkpoint.hpp"
#include "h5file.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

fs::path temp_file(const std::string& name) {
  return fs::temp_directory_path() / ("granshear-test-h5file-" + name);
}

std::vector<char> bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

Simulation small_simulation() {
  Particles p;
  for (int k = 0; k < 6; ++k) p.push_back(0.003 * k, 0.001 * (k % 2), 0.001 + 1e-4 * k);
  std::vector<Wall> walls(1);
  walls[0].name = "floor";
  walls[0].a = {-0.01, -0.002};
  walls[0].b = {0.03, -0.002};
  Simulation sim(EngineParams{}, p, walls);
  sim.set_time_step(0.3 * sim.critical_time_step());  // as the case runner does before saving
  return sim;
}

TEST(H5File, StateSavedBeforeItsFirstStepRestores) {
  // No neighbour build yet: no reference positions, a forced rebuild pending.
  const Simulation a = small_simulation();
  const fs::path path = temp_file("fresh.h5");
  {
    H5File f(path.string(), 'w');
    save_simulation(f, "/state", a);
  }
  const H5File f(path.string(), 'r');
  Simulation b(EngineParams{}, load_particles(f, "/state"), load_walls(f, "/state"));
  EXPECT_NO_THROW(restore_simulation(f, "/state", b));
  EXPECT_EQ(b.particles().x, a.particles().x);
  b.run(10);  // and it runs
  fs::remove(path);
}

TEST(H5File, ImageInMemoryReadsAsTheFile) {
  Simulation a = small_simulation();
  a.run(20);
  const fs::path path = temp_file("image.h5");
  {
    H5File f(path.string(), 'w');
    save_simulation(f, "/state", a);
    f.attr("/", "stage", std::string("shear"));
  }
  const std::vector<char> img = bytes_of(path);
  const H5File disk(path.string(), 'r'), mem("image.h5", img.data(), img.size());
  EXPECT_EQ(mem.attr_string("/", "stage"), "shear");
  EXPECT_EQ(mem.read_doubles("/state/particles/x"), disk.read_doubles("/state/particles/x"));
  Simulation b(EngineParams{}, load_particles(mem, "/state"), load_walls(mem, "/state"));
  restore_simulation(mem, "/state", b);
  EXPECT_EQ(b.step_count(), a.step_count());
  fs::remove(path);
}

std::string damage_of(const std::vector<char>& img) {
  try {
    const H5File f("damaged.h5", img.data(), img.size());
    Simulation b(EngineParams{}, load_particles(f, "/state"), load_walls(f, "/state"));
    restore_simulation(f, "/state", b);
  } catch (const DamagedFile& e) {
    return e.what();
  }
  return "";
}

TEST(H5File, DamageOfEveryKindIsADamagedFileNamingIt) {
  Simulation a = small_simulation();
  a.run(20);
  const fs::path path = temp_file("damage.h5");
  {
    H5File f(path.string(), 'w');
    save_simulation(f, "/state", a);
  }
  const std::vector<char> img = bytes_of(path);
  fs::remove(path);
  ASSERT_EQ(damage_of(img), "");
  // Truncated anywhere, garbled anywhere (every 97th byte, one at a time): refused or, where
  // the byte is unused, read as the same state; never another exception or a crash.
  for (const std::size_t cut : {std::size_t{0}, std::size_t{8}, img.size() / 2, img.size() - 1}) {
    const std::string e = damage_of(std::vector<char>(img.begin(), img.begin() + cut));
    EXPECT_EQ(e.rfind("damaged.h5: ", 0), 0u) << "cut at " << cut << ": " << e;
  }
  int refused = 0;
  for (std::size_t k = 0; k < img.size(); k += 97) {
    std::vector<char> g = img;
    g[k] = static_cast<char>(g[k] ^ 0x5a);
    const std::string e = damage_of(g);
    if (!e.empty()) {
      EXPECT_EQ(e.rfind("damaged.h5: ", 0), 0u) << e;
      ++refused;
    }
  }
  EXPECT_GT(refused, 0);
}

TEST(H5File, FileWithoutChecksumsIsRefused) {
  // Superblock version 0: what the library writes by default (and earlier versions of this
  // program did).
  const fs::path path = temp_file("v0.h5");
  const hid_t id = H5Fcreate(path.string().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(id, 0);
  H5Fclose(id);
  try {
    H5File f(path.string(), 'r');
    ADD_FAILURE() << "opened";
  } catch (const DamagedFile& e) {
    EXPECT_NE(std::string(e.what()).find("superblock version 0"), std::string::npos) << e.what();
  }
  fs::remove(path);
  EXPECT_THROW(H5File(temp_file("missing.h5").string(), 'r'), DamagedFile);
}

}  // namespace
}  // namespace gs
