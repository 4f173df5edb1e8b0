#include "h5file.hpp"

#include <stdexcept>

#include <fmt/format.h>

namespace gs {
namespace {

void check(herr_t s, const std::string& what) {
  if (s < 0) throw std::runtime_error(what);
}

}  // namespace

H5File::H5File(const std::string& path, char mode) : path_(path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become exceptions with our messages
  if (mode == 'w') {
    hid_t fcpl = H5Pcreate(H5P_FILE_CREATE);
    H5Pset_obj_track_times(fcpl, false);  // root group without timestamps
    file_ = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT);
    H5Pclose(fcpl);
  } else {
    file_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  }
  if (file_ < 0)
    throw std::runtime_error(
        fmt::format("{}: cannot {} HDF5 file", path, mode == 'w' ? "create" : "open"));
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

std::size_t H5File::elements(const std::string& name) const {
  hid_t ds = H5Dopen2(file_, name.c_str(), H5P_DEFAULT);
  if (ds < 0) throw std::runtime_error(fmt::format("{}: missing dataset {}", path_, name));
  hid_t space = H5Dget_space(ds);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  H5Sclose(space);
  H5Dclose(ds);
  return static_cast<std::size_t>(n);
}

std::size_t H5File::rows(const std::string& name) const {
  hid_t ds = H5Dopen2(file_, name.c_str(), H5P_DEFAULT);
  if (ds < 0) throw std::runtime_error(fmt::format("{}: missing dataset {}", path_, name));
  hid_t space = H5Dget_space(ds);
  hsize_t dims[2] = {0, 0};
  H5Sget_simple_extent_dims(space, dims, nullptr);
  H5Sclose(space);
  H5Dclose(ds);
  return static_cast<std::size_t>(dims[0]);
}

void H5File::read_raw(const std::string& name, hid_t type, void* data, std::size_t n) const {
  hid_t ds = H5Dopen2(file_, name.c_str(), H5P_DEFAULT);
  if (ds < 0) throw std::runtime_error(fmt::format("{}: missing dataset {}", path_, name));
  herr_t st = n ? H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) : 0;
  H5Dclose(ds);
  check(st, path_ + ": read " + name);
}

std::vector<double> H5File::read_doubles(const std::string& name) const {
  std::vector<double> v(elements(name));
  read_raw(name, H5T_NATIVE_DOUBLE, v.data(), v.size());
  return v;
}
std::vector<std::int64_t> H5File::read_int64(const std::string& name) const {
  std::vector<std::int64_t> v(elements(name));
  read_raw(name, H5T_NATIVE_INT64, v.data(), v.size());
  return v;
}
std::vector<std::int32_t> H5File::read_int32(const std::string& name) const {
  std::vector<std::int32_t> v(elements(name));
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

double H5File::attr_double(const std::string& obj, const std::string& name) const {
  double v = 0;
  hid_t a = H5Aopen_by_name(file_, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) throw std::runtime_error(fmt::format("{}: missing attribute {}@{}", path_, obj, name));
  herr_t st = H5Aread(a, H5T_NATIVE_DOUBLE, &v);
  H5Aclose(a);
  check(st, path_ + ": read attribute " + name);
  return v;
}

std::int64_t H5File::attr_int(const std::string& obj, const std::string& name) const {
  std::int64_t v = 0;
  hid_t a = H5Aopen_by_name(file_, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) throw std::runtime_error(fmt::format("{}: missing attribute {}@{}", path_, obj, name));
  herr_t st = H5Aread(a, H5T_NATIVE_INT64, &v);
  H5Aclose(a);
  check(st, path_ + ": read attribute " + name);
  return v;
}

std::string H5File::attr_string(const std::string& obj, const std::string& name) const {
  hid_t a = H5Aopen_by_name(file_, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) throw std::runtime_error(fmt::format("{}: missing attribute {}@{}", path_, obj, name));
  hid_t type = H5Aget_type(a);
  const std::size_t size = H5Tget_size(type);
  std::string s(size, '\0');
  herr_t st = H5Aread(a, type, s.data());
  H5Tclose(type);
  H5Aclose(a);
  check(st, path_ + ": read attribute " + name);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

}  // namespace gs
