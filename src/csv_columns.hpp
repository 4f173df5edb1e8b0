#pragma once
// The columns of a CSV stream, declared once: each column's name (with its unit as a suffix, as
// every output of the program names them), the format of its value and how the value is read
// from a row. The header and every row come from the same list, so that a column cannot be
// added to one and not the other, and a test can hold the documentation's column tables to the
// list (tests/test_outputs.cpp).
#include <cstdio>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include <fmt/format.h>

namespace gs {

/// The cells of one line of a CSV file (split at every comma; a carriage return dropped): how
/// the program reads back the tables it wrote.
inline std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : line) {
    if (ch == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (ch != '\r') {
      cur += ch;
    }
  }
  out.push_back(cur);
  return out;
}

template <class Row>
struct CsvColumn {
  std::string name;  ///< e.g. "shear_disp_mm"
  std::function<void(std::string& out, const Row& row)> write;
};

/// A column whose value `get(row)` is formatted with `spec` (an fmt replacement field, e.g.
/// "{:.6f}").
template <class Row, class Get>
CsvColumn<Row> csv_column(std::string name, const char* spec, Get get) {
  return {std::move(name), [spec, get](std::string& out, const Row& row) {
            fmt::format_to(std::back_inserter(out), fmt::runtime(spec), get(row));
          }};
}

/// The header line (names joined by commas, with the line's end).
template <class Row>
std::string csv_header(const std::vector<CsvColumn<Row>>& columns) {
  std::string h;
  for (const auto& c : columns) {
    if (!h.empty()) h += ',';
    h += c.name;
  }
  return h + '\n';
}

/// The names of the columns, in order.
template <class Row>
std::vector<std::string> csv_names(const std::vector<CsvColumn<Row>>& columns) {
  std::vector<std::string> names;
  for (const auto& c : columns) names.push_back(c.name);
  return names;
}

/// Writes one row to `f`.
template <class Row>
void write_csv_row(std::FILE* f, const std::vector<CsvColumn<Row>>& columns, const Row& row) {
  std::string line;
  for (std::size_t k = 0; k < columns.size(); ++k) {
    if (k > 0) line += ',';
    columns[k].write(line, row);
  }
  line += '\n';
  std::fputs(line.c_str(), f);
}

}  // namespace gs
