#include "contact_list.hpp"

#include <algorithm>
#include <numeric>

namespace gs {
namespace {

template <class T>
std::vector<T> permuted(const std::vector<T>& v, const std::vector<std::size_t>& order) {
  std::vector<T> out(v.size());
  for (std::size_t k = 0; k < order.size(); ++k) out[k] = v[order[k]];
  return out;
}

}  // namespace

void PairContacts::rebuild(const PairCandidates& cand, std::size_t num_particles) {
  if (!in_pair_order()) restore_order(num_particles);  // after partition_touching
  const std::size_t m = cand.i.size();
  std::vector<double> nfs(m, 0.0), nmom(m, 0.0), nfn(m, 0.0);
  // Linear merge of two (i, j)-sorted lists.
  std::size_t a = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const std::int64_t key = (static_cast<std::int64_t>(cand.i[k]) << 32) | cand.j[k];
    while (a < i.size() && ((static_cast<std::int64_t>(i[a]) << 32) | j[a]) < key) ++a;
    if (a < i.size() && i[a] == cand.i[k] && j[a] == cand.j[k]) {
      nfs[k] = fs[a];
      nmom[k] = moment[a];
      nfn[k] = fn[a];
    }
  }
  i = cand.i;
  j = cand.j;
  fs = std::move(nfs);
  moment = std::move(nmom);
  fn = std::move(nfn);
  index(num_particles);
}

void PairContacts::remap(const std::vector<std::int32_t>& old_to_new, std::size_t num_particles) {
  const std::size_t m = i.size();
  for (std::size_t k = 0; k < m; ++k) {
    std::int32_t a = old_to_new[i[k]], b = old_to_new[j[k]];
    if (a > b) {
      // Swapping the roles of i and j flips n and t: F_s (force on j along t) is unchanged, the
      // rolling moment (+M on i) changes sign.
      std::swap(a, b);
      moment[k] = -moment[k];
    }
    i[k] = a;
    j[k] = b;
  }
  restore_order(num_particles);
}

void PairContacts::restore_order(std::size_t num_particles) {
  const std::size_t m = i.size();
  // Counting sort by i, then the few contacts of each i by j.
  std::vector<std::int32_t> start(num_particles + 1, 0);
  for (std::size_t k = 0; k < m; ++k) ++start[i[k] + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<std::size_t> order(m);
  {
    std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < m; ++k) order[fill[i[k]]++] = k;
  }
  for (std::size_t p = 0; p < num_particles; ++p) {
    auto* lo = order.data() + start[p];
    auto* hi = order.data() + start[p + 1];
    for (auto* a = lo + 1; a < hi; ++a)  // insertion sort: a handful of entries
      for (auto* b = a; b > lo && j[*(b - 1)] > j[*b]; --b) std::swap(*(b - 1), *b);
  }
  apply(order);
  index(num_particles);
}

void PairContacts::apply(const std::vector<std::size_t>& order) {
  i = permuted(i, order);
  j = permuted(j, order);
  fs = permuted(fs, order);
  moment = permuted(moment, order);
  fn = permuted(fn, order);
}

bool PairContacts::in_pair_order() const {
  for (std::size_t k = 1; k < i.size(); ++k)
    if (i[k - 1] > i[k] || (i[k - 1] == i[k] && j[k - 1] >= j[k])) return false;
  return true;
}

void PairContacts::partition_touching(std::size_t band, std::size_t num_particles) {
  // Within each band, the contacts touching in the last step first, then the open ones, each
  // part in (i, j) order. The band boundaries of i_start stay valid (it counts contacts by i).
  const std::size_t m = i.size();
  std::vector<std::size_t> order;
  order.reserve(m);
  for (std::size_t p_lo = 0; p_lo < num_particles; p_lo += band) {
    const std::size_t p_hi = std::min(num_particles, p_lo + band);
    const auto c_lo = static_cast<std::size_t>(i_start[p_lo]);
    const auto c_hi = static_cast<std::size_t>(i_start[p_hi]);
    for (std::size_t k = c_lo; k < c_hi; ++k)
      if (fn[k] > 0.0) order.push_back(k);
    for (std::size_t k = c_lo; k < c_hi; ++k)
      if (!(fn[k] > 0.0)) order.push_back(k);
  }
  apply(order);
}

void PairContacts::update_radii(const std::vector<double>& r) {
  rbar.resize(i.size());
  inv_rbar2.resize(i.size());
  for (std::size_t k = 0; k < i.size(); ++k) {
    rbar[k] = r[i[k]] * r[j[k]] / (r[i[k]] + r[j[k]]);
    inv_rbar2[k] = 1.0 / (rbar[k] * rbar[k]);
  }
}

std::size_t PairContacts::touching() const {
  return static_cast<std::size_t>(
      std::count_if(fn.begin(), fn.end(), [](double f) { return f > 0.0; }));
}

void PairContacts::index(std::size_t num_particles) {
  i_start.assign(num_particles + 1, 0);
  for (std::size_t k = 0; k < i.size(); ++k) ++i_start[i[k] + 1];
  std::partial_sum(i_start.begin(), i_start.end(), i_start.begin());
}

void WallContacts::rebuild(const std::vector<std::int32_t>& cp,
                           const std::vector<std::int32_t>& cw) {
  const std::size_t m = cp.size();
  std::vector<double> nfs(m, 0.0), nmom(m, 0.0), nfn(m, 0.0);
  std::size_t a = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const std::int64_t key = (static_cast<std::int64_t>(cp[k]) << 32) | cw[k];
    while (a < p.size() && ((static_cast<std::int64_t>(p[a]) << 32) | w[a]) < key) ++a;
    if (a < p.size() && p[a] == cp[k] && w[a] == cw[k]) {
      nfs[k] = fs[a];
      nmom[k] = moment[a];
      nfn[k] = fn[a];
    }
  }
  p = cp;
  w = cw;
  fs = std::move(nfs);
  moment = std::move(nmom);
  fn = std::move(nfn);
}

void WallContacts::remap(const std::vector<std::int32_t>& old_to_new) {
  const std::size_t m = p.size();
  for (std::size_t k = 0; k < m; ++k) p[k] = old_to_new[p[k]];
  std::vector<std::size_t> order(m);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t x, std::size_t y) { return p[x] != p[y] ? p[x] < p[y] : w[x] < w[y]; });
  p = permuted(p, order);
  w = permuted(w, order);
  fs = permuted(fs, order);
  moment = permuted(moment, order);
  fn = permuted(fn, order);
}

}  // namespace gs
