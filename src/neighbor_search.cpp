#include "neighbor_search.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "contact_law.hpp"

namespace gs {
namespace {

struct Grid {
  double x0 = 0, y0 = 0, h = 1;
  int nx = 1, ny = 1;
  std::vector<std::int32_t> start;  // cell -> first entry in `items`, size nx*ny+1
  std::vector<std::int32_t> items;  // particle indices grouped by cell, ascending within a cell

  int cell_x(double x) const { return std::clamp(static_cast<int>((x - x0) / h), 0, nx - 1); }
  int cell_y(double y) const { return std::clamp(static_cast<int>((y - y0) / h), 0, ny - 1); }
};

Grid build_grid(const Particles& p, double h) {
  Grid g;
  const std::size_t n = p.size();
  double xmin = std::numeric_limits<double>::max(), ymin = xmin;
  double xmax = std::numeric_limits<double>::lowest(), ymax = xmax;
  for (std::size_t k = 0; k < n; ++k) {
    xmin = std::min(xmin, p.x[k]);
    xmax = std::max(xmax, p.x[k]);
    ymin = std::min(ymin, p.y[k]);
    ymax = std::max(ymax, p.y[k]);
  }
  if (n == 0) xmin = xmax = ymin = ymax = 0.0;
  // Cap the cell count so a stray particle far away cannot make the grid huge: larger cells are
  // still correct, only slower.
  const double max_cells_1d = 1 << 12;
  h = std::max({h, (xmax - xmin) / (max_cells_1d - 1), (ymax - ymin) / (max_cells_1d - 1)});
  g.h = h;
  g.x0 = xmin;
  g.y0 = ymin;
  g.nx = static_cast<int>(std::floor((xmax - xmin) / h) + 1);
  g.ny = static_cast<int>(std::floor((ymax - ymin) / h) + 1);
  g.start.assign(static_cast<std::size_t>(g.nx) * g.ny + 1, 0);
  std::vector<std::int32_t> cell_of(n);
  for (std::size_t k = 0; k < n; ++k) {
    cell_of[k] = g.cell_y(p.y[k]) * g.nx + g.cell_x(p.x[k]);
    ++g.start[cell_of[k] + 1];
  }
  std::partial_sum(g.start.begin(), g.start.end(), g.start.begin());
  g.items.resize(n);
  std::vector<std::int32_t> fill(g.start.begin(), g.start.end() - 1);
  for (std::size_t k = 0; k < n; ++k) g.items[fill[cell_of[k]]++] = static_cast<std::int32_t>(k);
  return g;
}

}  // namespace

PairCandidates find_pair_candidates(const Particles& p, double skin) {
  const std::size_t n = p.size();
  PairCandidates out;
  if (n < 2) return out;
  const double rmax = *std::max_element(p.r.begin(), p.r.end());
  const Grid g = build_grid(p, 2.0 * rmax + skin);

  // Each particle's candidates j > i, stored per block, then copied to their place in the
  // output (the blocks' offsets summed in between).
  constexpr std::int64_t kBlock = 512;
  const std::int64_t nblocks = (static_cast<std::int64_t>(n) + kBlock - 1) / kBlock;
  std::vector<std::vector<std::int32_t>> block_j(nblocks);
  std::vector<std::vector<std::int32_t>> block_count(nblocks);
  std::vector<std::size_t> offset(nblocks + 1, 0);
#pragma omp parallel
  {
#pragma omp for schedule(dynamic, 4)
    for (std::int64_t b = 0; b < nblocks; ++b) {
      const std::int64_t lo = b * kBlock, hi = std::min<std::int64_t>(lo + kBlock, n);
      auto& js = block_j[b];
      auto& counts = block_count[b];
      counts.resize(hi - lo);
      js.reserve(static_cast<std::size_t>(4 * (hi - lo)));
      std::vector<std::int32_t> mine;
      for (std::int64_t i = lo; i < hi; ++i) {
        const double xi = p.x[i], yi = p.y[i], ri = p.r[i];
        const int cx = g.cell_x(xi), cy = g.cell_y(yi);
        const int gx0 = std::max(cx - 1, 0), gx1 = std::min(cx + 1, g.nx - 1);
        const int gy0 = std::max(cy - 1, 0), gy1 = std::min(cy + 1, g.ny - 1);
        // Room for every particle of the 3 x 3 cells: each is stored, and kept (the count
        // advanced) only if it is a candidate. Without branches: whether j > i and whether it
        // is near are both close to random, and mispredicted branches cost more than the tests.
        std::size_t room = 0;
        for (int gy = gy0; gy <= gy1; ++gy)
          room += static_cast<std::size_t>(g.start[gy * g.nx + gx1 + 1] - g.start[gy * g.nx + gx0]);
        if (mine.size() < room) mine.resize(room);
        std::size_t found = 0;
        for (int gy = gy0; gy <= gy1; ++gy) {
          // The cells of a row are contiguous in `items`.
          const std::int32_t k0 = g.start[gy * g.nx + gx0], k1 = g.start[gy * g.nx + gx1 + 1];
          for (std::int32_t k = k0; k < k1; ++k) {
            const std::int32_t j = g.items[k];
            const double dx = p.x[j] - xi, dy = p.y[j] - yi;
            const double cut = ri + p.r[j] + skin;
            mine[found] = j;
            found += static_cast<std::size_t>((j > i) & (dx * dx + dy * dy < cut * cut));
          }
        }
        // A handful of entries: insertion sort.
        for (std::size_t a = 1; a < found; ++a)
          for (std::size_t c = a; c > 0 && mine[c - 1] > mine[c]; --c)
            std::swap(mine[c - 1], mine[c]);
        counts[i - lo] = static_cast<std::int32_t>(found);
        js.insert(js.end(), mine.begin(), mine.begin() + static_cast<std::ptrdiff_t>(found));
      }
    }
#pragma omp single
    {
      for (std::int64_t b = 0; b < nblocks; ++b) offset[b + 1] = offset[b] + block_j[b].size();
      out.i.resize(offset[nblocks]);
      out.j.resize(offset[nblocks]);
    }
#pragma omp for schedule(static)
    for (std::int64_t b = 0; b < nblocks; ++b) {
      const auto lo = static_cast<std::int32_t>(b * kBlock);
      std::size_t k = offset[b];
      std::copy(block_j[b].begin(), block_j[b].end(),
                out.j.begin() + static_cast<std::ptrdiff_t>(k));
      for (std::size_t q = 0; q < block_count[b].size(); ++q)
        for (std::int32_t c = 0; c < block_count[b][q]; ++c)
          out.i[k++] = lo + static_cast<std::int32_t>(q);
    }
  }
  return out;
}

PairCandidates find_pair_candidates_brute_force(const Particles& p, double skin) {
  PairCandidates out;
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
      const double cut = p.r[i] + p.r[j] + skin;
      if (dx * dx + dy * dy < cut * cut) {
        out.i.push_back(static_cast<std::int32_t>(i));
        out.j.push_back(static_cast<std::int32_t>(j));
      }
    }
  }
  return out;
}

void find_wall_candidates(const Particles& p, const std::vector<Wall>& walls, double skin,
                          std::vector<std::int32_t>& out_p, std::vector<std::int32_t>& out_w) {
  out_p.clear();
  out_w.clear();
  for (std::size_t k = 0; k < p.size(); ++k) {
    const Vec2 c{p.x[k], p.y[k]};
    for (std::size_t w = 0; w < walls.size(); ++w) {
      const Vec2 q = closest_point_on_segment(walls[w].a, walls[w].b, c);
      const double cut = p.r[k] + skin;
      if (norm2(c - q) < cut * cut) {
        out_p.push_back(static_cast<std::int32_t>(k));
        out_w.push_back(static_cast<std::int32_t>(w));
      }
    }
  }
}

std::vector<std::int32_t> spatial_order(const Particles& p, double cell) {
  const std::size_t n = p.size();
  std::vector<std::int32_t> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  if (n == 0) return perm;
  const Grid g = build_grid(p, cell);
  // Lines of cells across the short side of the domain, visited one after the other along the
  // long side, each in the same direction (raster, not boustrophedon): contacting particles are
  // then at most about one line of cells apart in the order, which keeps the engine's bands
  // narrow and the particles a contact loop touches within a small window of memory.
  std::size_t k = 0;
  const bool columns = g.nx >= g.ny;
  const int lines = columns ? g.nx : g.ny, along = columns ? g.ny : g.nx;
  for (int a = 0; a < lines; ++a) {
    for (int b = 0; b < along; ++b) {
      const int c = columns ? b * g.nx + a : a * g.nx + b;
      for (std::int32_t q = g.start[c]; q < g.start[c + 1]; ++q) perm[k++] = g.items[q];
    }
  }
  return perm;
}

}  // namespace gs
