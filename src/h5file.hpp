#pragma once
// A thin RAII layer over the HDF5 C API: create/open files and groups, write and read 1D/2D
// datasets of double and integers, scalar attributes. Everything the program stores in HDF5 goes
// through here, so the layout stays plain (h5py and ParaView's XDMF reader open it directly).
#include <cstdint>
#include <string>
#include <vector>

#include <hdf5.h>

namespace gs {

class H5File {
 public:
  /// mode 'w': create/truncate; 'r': read only.
  H5File(const std::string& path, char mode);
  ~H5File();
  H5File(const H5File&) = delete;
  H5File& operator=(const H5File&) = delete;

  const std::string& path() const { return path_; }
  void group(const std::string& name);  ///< creates a group (parents must exist)
  bool exists(const std::string& name) const;

  void write(const std::string& name, const std::vector<double>& v, std::size_t cols = 1);
  void write(const std::string& name, const std::vector<std::int64_t>& v, std::size_t cols = 1);
  void write(const std::string& name, const std::vector<std::int32_t>& v, std::size_t cols = 1);
  void attr(const std::string& obj, const std::string& name, double v);
  void attr(const std::string& obj, const std::string& name, std::int64_t v);
  void attr(const std::string& obj, const std::string& name, const std::string& v);

  std::vector<double> read_doubles(const std::string& name) const;
  std::vector<std::int64_t> read_int64(const std::string& name) const;
  std::vector<std::int32_t> read_int32(const std::string& name) const;
  double attr_double(const std::string& obj, const std::string& name) const;
  std::int64_t attr_int(const std::string& obj, const std::string& name) const;
  std::string attr_string(const std::string& obj, const std::string& name) const;
  /// Rows of a dataset (first dimension).
  std::size_t rows(const std::string& name) const;
  void flush();

 private:
  void write_raw(const std::string& name, hid_t type, const void* data, std::size_t n,
                 std::size_t cols);
  void read_raw(const std::string& name, hid_t type, void* data, std::size_t n) const;
  std::size_t elements(const std::string& name) const;
  hid_t file_ = -1;
  std::string path_;
};

}  // namespace gs
