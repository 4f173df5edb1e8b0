#pragma once
// A thin RAII layer over the HDF5 C API: create/open files and groups, write and read 1D/2D
// datasets of double and integers, scalar attributes. Strings are fixed-length ASCII (`attr`, the
// checkpoint's records) or variable-length UTF-8 (`text_attr`, the outputs people read: h5py
// returns those as str, the others as bytes). Everything the program stores in HDF5 goes
// through here, so the layout stays plain (h5py and ParaView's XDMF reader open it directly).
//
// Damaged files: every failure to open or read a file (truncated, garbled, not HDF5, a dataset or
// attribute missing or of another shape or type) is a DamagedFile naming the file and what is
// wrong, which the program maps to exit code 2 like any bad input; never a crash. To that end
// files are written in the HDF5 1.10 format (h5py and ParaView built on HDF5 1.10 or later read
// it), whose metadata (superblock, object headers, indexes)
// carries checksums that the library verifies on reading, with a Fletcher-32 checksum on the
// values of every dataset, and reading refuses files without them (superblock versions 0 and 1)
// before the library parses anything. Sizes read from a file are
// checked against the file's own size before any memory is allocated for them.
#include <cstdint>
#include <string>
#include <vector>

#include <hdf5.h>
#include <nlohmann/json.hpp>

#include "json_input.hpp"

namespace gs {

/// A file that cannot be read as what it should be: an input error (exit code 2) whose message
/// names the file and what is wrong with it.
class DamagedFile : public InputError {
 public:
  using InputError::InputError;
};

class H5File {
 public:
  /// mode 'w': create/truncate; 'r': read only (DamagedFile if it cannot be read).
  H5File(const std::string& path, char mode);
  /// Read only, from the image of a file in memory; `name` stands for the file in messages.
  H5File(const std::string& name, const void* image, std::size_t size);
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
  /// A variable-length UTF-8 string (h5py reads it as str).
  void text_attr(const std::string& obj, const std::string& name, const std::string& v);

  std::vector<double> read_doubles(const std::string& name) const;
  std::vector<std::int64_t> read_int64(const std::string& name) const;
  std::vector<std::int32_t> read_int32(const std::string& name) const;
  double attr_double(const std::string& obj, const std::string& name) const;
  std::int64_t attr_int(const std::string& obj, const std::string& name) const;
  std::string attr_string(const std::string& obj, const std::string& name) const;
  /// A string attribute holding JSON, parsed (DamagedFile if it is not JSON).
  nlohmann::json attr_json(const std::string& obj, const std::string& name) const;
  /// Rows of a dataset (first dimension).
  std::size_t rows(const std::string& name) const;
  void flush();

  /// Throws DamagedFile "<file>: <what>": for checks of a file's content by its readers.
  [[noreturn]] void damaged(const std::string& what) const;

 private:
  void open_checked(hid_t fapl, const unsigned char* head, std::size_t head_size);
  void write_raw(const std::string& name, hid_t type, const void* data, std::size_t n,
                 std::size_t cols);
  void read_raw(const std::string& name, hid_t type, void* data, std::size_t n) const;
  std::size_t elements(const std::string& name, std::size_t element_size) const;
  hid_t open_scalar_attr(const std::string& obj, const std::string& name) const;
  hid_t file_ = -1;
  std::string path_;
  std::uint64_t file_size_ = 0;  ///< bytes of the file read (bounds what it can hold)
};

}  // namespace gs
