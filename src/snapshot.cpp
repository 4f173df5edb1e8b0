#include "snapshot.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>

#include <fmt/format.h>

#include "h5file.hpp"

namespace gs {
namespace {

void write_xdmf(const std::string& path, const std::string& h5name, std::size_t np, std::size_t nc,
                double time) {
  std::ofstream x(path);
  x << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"2.0\">\n <Domain>\n";
  x << fmt::format("  <Grid Name=\"particles\" GridType=\"Uniform\">\n   <Time Value=\"{}\"/>\n",
                   time);
  x << fmt::format("   <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\"/>\n", np);
  x << "   <Geometry GeometryType=\"XYZ\">\n";
  x << fmt::format(
      "    <DataItem Dimensions=\"{} 3\" NumberType=\"Float\" Precision=\"8\" "
      "Format=\"HDF\">{}:/particles/position</DataItem>\n",
      np, h5name);
  x << "   </Geometry>\n";
  const auto scalar = [&](const char* name, const char* ds, std::size_t n, const char* center) {
    x << fmt::format("   <Attribute Name=\"{}\" AttributeType=\"Scalar\" Center=\"{}\">\n", name,
                     center);
    x << fmt::format(
        "    <DataItem Dimensions=\"{}\" NumberType=\"Float\" Precision=\"8\" "
        "Format=\"HDF\">{}:{}</DataItem>\n",
        n, h5name, ds);
    x << "   </Attribute>\n";
  };
  const auto vector = [&](const char* name, const char* ds, std::size_t n, const char* center) {
    x << fmt::format("   <Attribute Name=\"{}\" AttributeType=\"Vector\" Center=\"{}\">\n", name,
                     center);
    x << fmt::format(
        "    <DataItem Dimensions=\"{} 3\" NumberType=\"Float\" Precision=\"8\" "
        "Format=\"HDF\">{}:{}</DataItem>\n",
        n, h5name, ds);
    x << "   </Attribute>\n";
  };
  scalar("radius", "/particles/radius", np, "Node");
  scalar("omega", "/particles/omega", np, "Node");
  scalar("theta", "/particles/theta", np, "Node");
  vector("velocity", "/particles/velocity", np, "Node");
  vector("force", "/particles/force", np, "Node");
  x << "  </Grid>\n";
  if (nc > 0) {
    x << fmt::format("  <Grid Name=\"contacts\" GridType=\"Uniform\">\n   <Time Value=\"{}\"/>\n",
                     time);
    x << fmt::format(
        "   <Topology TopologyType=\"Polyline\" NodesPerElement=\"2\" NumberOfElements=\"{}\">\n",
        nc);
    x << fmt::format(
        "    <DataItem Dimensions=\"{} 2\" NumberType=\"Int\" Precision=\"4\" "
        "Format=\"HDF\">{}:/contacts/lines</DataItem>\n",
        nc, h5name);
    x << "   </Topology>\n   <Geometry GeometryType=\"XYZ\">\n";
    x << fmt::format(
        "    <DataItem Dimensions=\"{} 3\" NumberType=\"Float\" Precision=\"8\" "
        "Format=\"HDF\">{}:/contacts/points</DataItem>\n",
        2 * nc, h5name);
    x << "   </Geometry>\n";
    scalar("normal_force", "/contacts/normal_force", nc, "Cell");
    scalar("shear_force", "/contacts/shear_force", nc, "Cell");
    scalar("rolling_moment", "/contacts/rolling_moment", nc, "Cell");
    x << "  </Grid>\n";
  }
  x << " </Domain>\n</Xdmf>\n";
  if (!x) throw std::runtime_error(path + ": cannot write XDMF file");
}

}  // namespace

void write_snapshot(const std::string& base, const Simulation& sim, const std::string& label,
                    const std::map<std::string, double>& extra) {
  const Particles& p = sim.particles();
  const std::size_t n = p.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return p.id[a] < p.id[b]; });

  const std::string h5path = base + ".h5", tmp = base + ".h5.tmp";
  // A failed write (a full disk) leaves no partial file behind, under either name.
  struct RemoveOnError {
    std::string a, b;
    bool armed = true;
    ~RemoveOnError() {
      if (!armed) return;
      std::error_code ec;
      std::filesystem::remove(a, ec);
      std::filesystem::remove(b, ec);
    }
  } guard{tmp, base + ".xdmf.tmp"};
  {
    H5File f(tmp, 'w');
    f.group("/particles");
    std::vector<std::int64_t> ids(n);
    std::vector<double> pos(3 * n), vel(3 * n), frc(3 * n), rad(n), om(n), th(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t q = order[k];
      ids[k] = p.id[q];
      pos[3 * k] = p.x[q];
      pos[3 * k + 1] = p.y[q];
      vel[3 * k] = p.vx[q];
      vel[3 * k + 1] = p.vy[q];
      frc[3 * k] = p.fx[q];
      frc[3 * k + 1] = p.fy[q];
      rad[k] = p.r[q];
      om[k] = p.w[q];
      th[k] = p.theta[q];
    }
    f.write("/particles/id", ids);
    f.write("/particles/position", pos, 3);
    f.write("/particles/radius", rad);
    f.write("/particles/velocity", vel, 3);
    f.write("/particles/omega", om);
    f.write("/particles/theta", th);
    f.write("/particles/force", frc, 3);

    const PairContacts& c = sim.pair_contacts();
    std::vector<std::int64_t> id1, id2;
    std::vector<double> pts, cpt, nrm, fn, fs, mr;
    std::vector<std::int32_t> lines;
    for (std::size_t k = 0; k < c.size(); ++k) {
      if (c.fn[k] <= 0.0) continue;
      const auto i = c.i[k], j = c.j[k];
      const double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
      const double d = std::hypot(dx, dy);
      const double nx = dx / d, ny = dy / d;
      // Contact point: middle of the overlap.
      const double s = p.r[i] - 0.5 * (p.r[i] + p.r[j] - d);
      const auto m = static_cast<std::int32_t>(id1.size());
      id1.push_back(p.id[i]);
      id2.push_back(p.id[j]);
      pts.insert(pts.end(), {p.x[i], p.y[i], 0.0, p.x[j], p.y[j], 0.0});
      lines.insert(lines.end(), {2 * m, 2 * m + 1});
      cpt.insert(cpt.end(), {p.x[i] + s * nx, p.y[i] + s * ny, 0.0});
      nrm.insert(nrm.end(), {nx, ny, 0.0});
      fn.push_back(c.fn[k]);
      fs.push_back(c.fs[k]);
      mr.push_back(c.moment[k]);
    }
    f.group("/contacts");
    f.write("/contacts/id1", id1);
    f.write("/contacts/id2", id2);
    f.write("/contacts/points", pts, 3);
    f.write("/contacts/lines", lines, 2);
    f.write("/contacts/contact_point", cpt, 3);
    f.write("/contacts/normal", nrm, 3);
    f.write("/contacts/normal_force", fn);
    f.write("/contacts/shear_force", fs);
    f.write("/contacts/rolling_moment", mr);

    const WallContacts& wc = sim.wall_contacts();
    const auto& walls = sim.walls();
    std::vector<std::int64_t> wpid, wid;
    std::vector<double> wcp, wfn, wfs;
    for (std::size_t k = 0; k < wc.size(); ++k) {
      if (wc.fn[k] <= 0.0) continue;
      const auto q = wc.p[k];
      const Wall& wl = walls[wc.w[k]];
      const Vec2 cp = closest_point_on_segment(wl.a, wl.b, p.position(q));
      wpid.push_back(p.id[q]);
      wid.push_back(wc.w[k]);
      wcp.insert(wcp.end(), {cp.x, cp.y, 0.0});
      wfn.push_back(wc.fn[k]);
      wfs.push_back(wc.fs[k]);
    }
    f.group("/wall_contacts");
    f.write("/wall_contacts/particle_id", wpid);
    f.write("/wall_contacts/wall", wid);
    f.write("/wall_contacts/contact_point", wcp, 3);
    f.write("/wall_contacts/normal_force", wfn);
    f.write("/wall_contacts/shear_force", wfs);

    f.group("/walls");
    std::vector<double> wa, wb, wv, wf;
    std::string names;
    for (const auto& wl : walls) {
      wa.insert(wa.end(), {wl.a.x, wl.a.y});
      wb.insert(wb.end(), {wl.b.x, wl.b.y});
      wv.insert(wv.end(), {wl.velocity.x, wl.velocity.y});
      wf.insert(wf.end(), {wl.force.x, wl.force.y});
      names += (names.empty() ? "" : ",") + wl.name;
    }
    f.write("/walls/a", wa, 2);
    f.write("/walls/b", wb, 2);
    f.write("/walls/velocity", wv, 2);
    f.write("/walls/force", wf, 2);
    f.attr("/walls", "names", names);

    f.attr("/", "time", sim.time());
    f.attr("/", "step", static_cast<std::int64_t>(sim.step_count()));
    f.attr("/", "dt", sim.time_step());
    f.attr("/", "label", label);
    for (const auto& [k, v] : extra) f.attr("/", k, v);
    f.flush();
    write_xdmf(base + ".xdmf.tmp", std::filesystem::path(h5path).filename().string(), n, id1.size(),
               sim.time());
  }
  std::filesystem::rename(tmp, h5path);
  std::filesystem::rename(base + ".xdmf.tmp", base + ".xdmf");
  guard.armed = false;
}

}  // namespace gs
