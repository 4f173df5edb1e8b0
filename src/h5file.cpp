#include "h5file.hpp"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include <fmt/format.h>

namespace gs {
namespace {

void check(herr_t s, const std::string& what) {
  if (s < 0) throw std::runtime_error(what);
}

/// The innermost message of HDF5's error stack (what the library found wrong), then clears it.
std::string hdf5_error() {
  std::string msg;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* out) -> herr_t {
        auto& m = *static_cast<std::string*>(out);
        if (m.empty() && e && e->desc && *e->desc) m = e->desc;
        (void)n;
        return 0;
      },
      &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg.empty() ? "unknown error" : msg;
}

/// HDF5's signature, at the start of a file without a user block (this program's files).
constexpr unsigned char kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};

}  // namespace

H5File::H5File(const std::string& path, char mode) : path_(path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become exceptions with our messages
  if (mode == 'w') {
    hid_t fcpl = H5Pcreate(H5P_FILE_CREATE);
    H5Pset_obj_track_times(fcpl, false);  // root group without timestamps
    // The 1.10 format: checksums on all metadata, so that a damaged file is found out (and a
    // dataset of one chunk is indexed without a B-tree: files as small as contiguous ones).
    hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    H5Pset_libver_bounds(fapl, H5F_LIBVER_V110, H5F_LIBVER_LATEST);
    file_ = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl, fapl);
    H5Pclose(fapl);
    H5Pclose(fcpl);
    if (file_ < 0)
      throw std::runtime_error(fmt::format(
          "{}: cannot create HDF5 file (disk full or no permission?): {}", path, hdf5_error()));
    return;
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw DamagedFile(fmt::format("{}: no such file", path));
  unsigned char head[9] = {0};
  std::size_t got = 0;
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    got = std::fread(head, 1, sizeof(head), f);
    std::fclose(f);
  } else {
    throw DamagedFile(fmt::format("{}: cannot read the file", path));
  }
  open_checked(H5P_DEFAULT, head, got);
}

H5File::H5File(const std::string& name, const void* image, std::size_t size) : path_(name) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const auto* bytes = static_cast<const unsigned char*>(image);
  if (size < 9) open_checked(H5P_DEFAULT, bytes, size);  // refused before any opening
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_core(fapl, 1 << 16, false);  // in memory, nothing written back
  H5Pset_file_image(fapl, const_cast<void*>(image), size);
  try {
    open_checked(fapl, bytes, size);
  } catch (...) {
    H5Pclose(fapl);
    throw;
  }
  H5Pclose(fapl);
}

void H5File::open_checked(hid_t fapl, const unsigned char* head, std::size_t head_size) {
  if (head_size < 9 || !std::equal(kSignature, kSignature + 8, head))
    damaged("not an HDF5 file (truncated or garbled: no HDF5 signature at its start)");
  if (head[8] < 2)
    damaged(fmt::format(
        "HDF5 superblock version {}: a file without checksums, not written by this version of "
        "the program (or damaged); remove it",
        head[8]));
  file_ = H5Fopen(path_.c_str(), H5F_ACC_RDONLY, fapl);
  if (file_ < 0)
    damaged(fmt::format("damaged HDF5 file (truncated or garbled?): {}", hdf5_error()));
  hsize_t size = 0;
  if (H5Fget_filesize(file_, &size) < 0) damaged("cannot tell the size of the file");
  file_size_ = size;
}

void H5File::damaged(const std::string& what) const {
  throw DamagedFile(fmt::format("{}: {}", path_, what));
}

H5File::~H5File() {
  if (file_ >= 0) H5Fclose(file_);
}

void H5File::flush() {
  check(H5Fflush(file_, H5F_SCOPE_GLOBAL), path_ + ": cannot write the file (disk full?)");
}

void H5File::group(const std::string& name) {
  hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
  H5Pset_obj_track_times(gcpl, false);
  hid_t g = H5Gcreate2(file_, name.c_str(), H5P_DEFAULT, gcpl, H5P_DEFAULT);
  H5Pclose(gcpl);
  if (g < 0) throw std::runtime_error(fmt::format("{}: cannot create group {}", path_, name));
  H5Gclose(g);
}

bool H5File::exists(const std::string& name) const {
  return H5Lexists(file_, name.c_str(), H5P_DEFAULT) > 0;
}

void H5File::write_raw(const std::string& name, hid_t type, const void* data, std::size_t n,
                       std::size_t cols) {
  if (cols == 0 || n % cols != 0) throw std::logic_error("HDF5 write: bad shape for " + name);
  hsize_t dims[2] = {static_cast<hsize_t>(n / cols), static_cast<hsize_t>(cols)};
  hid_t space = H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr);
  hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_obj_track_times(dcpl, false);  // no timestamps: equal content gives equal files
  // The values carry a checksum too (Fletcher-32, which needs a chunked layout: one chunk of the
  // whole table, up to the library's 4 GiB per chunk), so that garbled data is found on reading.
  const double bytes = static_cast<double>(n) * static_cast<double>(H5Tget_size(type));
  if (n > 0 && bytes < 4e9) {
    H5Pset_chunk(dcpl, cols == 1 ? 1 : 2, dims);
    H5Pset_fletcher32(dcpl);
  }
  hid_t ds = H5Dcreate2(file_, name.c_str(), type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  H5Pclose(dcpl);
  if (ds < 0) {
    H5Sclose(space);
    throw std::runtime_error(fmt::format("{}: cannot create dataset {}", path_, name));
  }
  herr_t st = n ? H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) : 0;
  H5Dclose(ds);
  H5Sclose(space);
  check(st, path_ + ": write " + name);
}

void H5File::write(const std::string& name, const std::vector<double>& v, std::size_t cols) {
  write_raw(name, H5T_NATIVE_DOUBLE, v.data(), v.size(), cols);
}
void H5File::write(const std::string& name, const std::vector<std::int64_t>& v, std::size_t cols) {
  write_raw(name, H5T_NATIVE_INT64, v.data(), v.size(), cols);
}
void H5File::write(const std::string& name, const std::vector<std::int32_t>& v, std::size_t cols) {
  write_raw(name, H5T_NATIVE_INT32, v.data(), v.size(), cols);
}

std::size_t H5File::elements(const std::string& name, std::size_t element_size) const {
  if (!exists(name)) damaged(fmt::format("missing dataset {}", name));
  hid_t ds = H5Dopen2(file_, name.c_str(), H5P_DEFAULT);
  if (ds < 0) damaged(fmt::format("cannot open dataset {} ({})", name, hdf5_error()));
  hid_t space = H5Dget_space(ds);
  const int rank = space >= 0 ? H5Sget_simple_extent_ndims(space) : -1;
  const hssize_t n = space >= 0 ? H5Sget_simple_extent_npoints(space) : -1;
  if (space >= 0) H5Sclose(space);
  H5Dclose(ds);
  if (rank < 0 || rank > 2 || n < 0)
    damaged(fmt::format("dataset {} is not a table of one or two dimensions", name));
  // The values are stored in the file (no compression here): they cannot outnumber its bytes.
  if (static_cast<double>(n) * static_cast<double>(element_size) > static_cast<double>(file_size_))
    damaged(fmt::format("dataset {} claims {} values, more than the file ({} bytes) can hold", name,
                        n, file_size_));
  return static_cast<std::size_t>(n);
}

std::size_t H5File::rows(const std::string& name) const {
  elements(name, 1);  // exists, of rank 1 or 2
  hid_t ds = H5Dopen2(file_, name.c_str(), H5P_DEFAULT);
  hid_t space = H5Dget_space(ds);
  hsize_t dims[2] = {0, 0};
  H5Sget_simple_extent_dims(space, dims, nullptr);
  H5Sclose(space);
  H5Dclose(ds);
  return static_cast<std::size_t>(dims[0]);
}

void H5File::read_raw(const std::string& name, hid_t type, void* data, std::size_t n) const {
  hid_t ds = H5Dopen2(file_, name.c_str(), H5P_DEFAULT);
  if (ds < 0) damaged(fmt::format("cannot open dataset {} ({})", name, hdf5_error()));
  hid_t ftype = H5Dget_type(ds);
  const H5T_class_t cls = ftype >= 0 ? H5Tget_class(ftype) : H5T_NO_CLASS;
  if (ftype >= 0) H5Tclose(ftype);
  if (cls != H5Tget_class(type)) {
    H5Dclose(ds);
    damaged(fmt::format("dataset {} holds {} where {} were expected", name,
                        cls == H5T_FLOAT     ? "floating-point numbers"
                        : cls == H5T_INTEGER ? "integers"
                                             : "other values",
                        H5Tget_class(type) == H5T_FLOAT ? "floating-point numbers" : "integers"));
  }
  const herr_t st = n ? H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) : 0;
  H5Dclose(ds);
  if (st < 0)
    damaged(
        fmt::format("cannot read dataset {}: its checksum does not match, or it is garbled ({})",
                    name, hdf5_error()));
}

std::vector<double> H5File::read_doubles(const std::string& name) const {
  std::vector<double> v(elements(name, sizeof(double)));
  read_raw(name, H5T_NATIVE_DOUBLE, v.data(), v.size());
  return v;
}
std::vector<std::int64_t> H5File::read_int64(const std::string& name) const {
  std::vector<std::int64_t> v(elements(name, sizeof(std::int64_t)));
  read_raw(name, H5T_NATIVE_INT64, v.data(), v.size());
  return v;
}
std::vector<std::int32_t> H5File::read_int32(const std::string& name) const {
  std::vector<std::int32_t> v(elements(name, sizeof(std::int32_t)));
  read_raw(name, H5T_NATIVE_INT32, v.data(), v.size());
  return v;
}

void H5File::attr(const std::string& obj, const std::string& name, double v) {
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate_by_name(file_, obj.c_str(), name.c_str(), H5T_NATIVE_DOUBLE, space,
                              H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  herr_t st = a >= 0 ? H5Awrite(a, H5T_NATIVE_DOUBLE, &v) : -1;
  if (a >= 0) H5Aclose(a);
  H5Sclose(space);
  check(st, path_ + ": attribute " + obj + "@" + name);
}

void H5File::attr(const std::string& obj, const std::string& name, std::int64_t v) {
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate_by_name(file_, obj.c_str(), name.c_str(), H5T_NATIVE_INT64, space,
                              H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  herr_t st = a >= 0 ? H5Awrite(a, H5T_NATIVE_INT64, &v) : -1;
  if (a >= 0) H5Aclose(a);
  H5Sclose(space);
  check(st, path_ + ": attribute " + obj + "@" + name);
}

void H5File::attr(const std::string& obj, const std::string& name, const std::string& v) {
  hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, v.size() + 1);
  H5Tset_strpad(type, H5T_STR_NULLTERM);
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate_by_name(file_, obj.c_str(), name.c_str(), type, space, H5P_DEFAULT,
                              H5P_DEFAULT, H5P_DEFAULT);
  herr_t st = a >= 0 ? H5Awrite(a, type, v.c_str()) : -1;
  if (a >= 0) H5Aclose(a);
  H5Sclose(space);
  H5Tclose(type);
  check(st, path_ + ": attribute " + obj + "@" + name);
}

void H5File::text_attr(const std::string& obj, const std::string& name, const std::string& v) {
  hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, H5T_VARIABLE);
  H5Tset_cset(type, H5T_CSET_UTF8);
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate_by_name(file_, obj.c_str(), name.c_str(), type, space, H5P_DEFAULT,
                              H5P_DEFAULT, H5P_DEFAULT);
  const char* p = v.c_str();
  herr_t st = a >= 0 ? H5Awrite(a, type, &p) : -1;
  if (a >= 0) H5Aclose(a);
  H5Sclose(space);
  H5Tclose(type);
  check(st, path_ + ": attribute " + obj + "@" + name);
}

hid_t H5File::open_scalar_attr(const std::string& obj, const std::string& name) const {
  if (!exists(obj) && obj != "/") damaged(fmt::format("missing group {}", obj));
  const htri_t there = H5Aexists_by_name(file_, obj.c_str(), name.c_str(), H5P_DEFAULT);
  if (there <= 0) damaged(fmt::format("missing attribute {}@{}", obj, name));
  hid_t a = H5Aopen_by_name(file_, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) damaged(fmt::format("cannot open attribute {}@{} ({})", obj, name, hdf5_error()));
  hid_t space = H5Aget_space(a);
  const hssize_t n = space >= 0 ? H5Sget_simple_extent_npoints(space) : -1;
  if (space >= 0) H5Sclose(space);
  if (n != 1) {
    H5Aclose(a);
    damaged(fmt::format("attribute {}@{} is not a single value", obj, name));
  }
  return a;
}

namespace {

/// Reads a scalar attribute of class `cls` into `out`; false if it is of another class or the
/// read fails.
bool read_attr(hid_t a, H5T_class_t cls, hid_t mem_type, void* out) {
  hid_t t = H5Aget_type(a);
  const bool ok = t >= 0 && H5Tget_class(t) == cls && H5Aread(a, mem_type, out) >= 0;
  if (t >= 0) H5Tclose(t);
  H5Aclose(a);
  return ok;
}

}  // namespace

double H5File::attr_double(const std::string& obj, const std::string& name) const {
  double v = 0;
  if (!read_attr(open_scalar_attr(obj, name), H5T_FLOAT, H5T_NATIVE_DOUBLE, &v))
    damaged(fmt::format("attribute {}@{} is not a floating-point number", obj, name));
  return v;
}

std::int64_t H5File::attr_int(const std::string& obj, const std::string& name) const {
  std::int64_t v = 0;
  if (!read_attr(open_scalar_attr(obj, name), H5T_INTEGER, H5T_NATIVE_INT64, &v))
    damaged(fmt::format("attribute {}@{} is not an integer", obj, name));
  return v;
}

std::string H5File::attr_string(const std::string& obj, const std::string& name) const {
  hid_t a = open_scalar_attr(obj, name);
  hid_t type = H5Aget_type(a);
  const bool is_string = type >= 0 && H5Tget_class(type) == H5T_STRING;
  const bool variable = is_string && H5Tis_variable_str(type) > 0;
  const std::size_t size = is_string && !variable ? H5Tget_size(type) : 0;
  if (!is_string || (!variable && (size == 0 || size > file_size_))) {
    if (type >= 0) H5Tclose(type);
    H5Aclose(a);
    damaged(fmt::format("attribute {}@{} is not a string of this program", obj, name));
  }
  std::string s;
  herr_t st = -1;
  if (variable) {  // text_attr's strings: the library allocates the value
    hid_t mem = H5Tcopy(H5T_C_S1);
    H5Tset_size(mem, H5T_VARIABLE);
    H5Tset_cset(mem, H5Tget_cset(type));
    char* p = nullptr;
    st = H5Aread(a, mem, &p);
    if (st >= 0 && p) {
      const std::size_t n = strnlen(p, file_size_ + 1);
      s.assign(p, n);
      if (n > file_size_) st = -1;
    }
    if (p) H5free_memory(p);
    H5Tclose(mem);
  } else {
    s.assign(size, '\0');
    st = H5Aread(a, type, s.data());
  }
  H5Tclose(type);
  H5Aclose(a);
  if (st < 0) damaged(fmt::format("cannot read attribute {}@{} ({})", obj, name, hdf5_error()));
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

nlohmann::json H5File::attr_json(const std::string& obj, const std::string& name) const {
  try {
    return nlohmann::json::parse(attr_string(obj, name));
  } catch (const nlohmann::json::exception& e) {
    damaged(fmt::format("attribute {}@{} is not JSON: {}", obj, name, e.what()));
  }
}

}  // namespace gs
