#include "tools/python/arrays.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

namespace cg::python {
using namespace pybind11::literals;
namespace {

std::string shape_str(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s += (d ? ", " : "") + std::to_string(a.shape(d));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// `h` as a C-contiguous array of T, from any real-valued numeric array or sequence; a
/// TypeError for other dtypes (strings, objects, complex, bool).
template <class T>
py::array_t<T, py::array::c_style | py::array::forcecast> numeric(const py::handle& h, const std::string& what) {
  if (h.is_none()) throw py::type_error(what + " must be a numeric array, not None");
  py::array a = py::array::ensure(h);
  if (!a) throw py::type_error(what + " must be a numeric array");
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::type_error(what + " must be a real numeric array (float32 preferred); got dtype " +
                         py::str(a.dtype()).cast<std::string>());
  auto t = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!t) throw py::type_error(what + ": cannot convert to " + (sizeof(T) == 4 ? "float32" : "float64"));
  return t;
}

}  // namespace

void read_actions(const py::handle& action, int envs, int c, std::vector<Vec2>& out, bool vec) {
  out.resize(static_cast<std::size_t>(envs) * c);
  if (c == 0 && action.is_none()) return;
  const auto a = numeric<float>(action, "action");
  const std::string expected =
      vec ? "(" + std::to_string(envs) + ", " + std::to_string(c) + ", 2)" : "(" + std::to_string(c) + ", 2)";
  const bool ok = vec ? (a.ndim() == 3 && a.shape(0) == envs && a.shape(1) == c && a.shape(2) == 2)
                      : (a.ndim() == 2 && a.shape(0) == c && a.shape(1) == 2);
  if (!ok)
    throw py::value_error("action has shape " + shape_str(a) + "; expected " + expected +
                          " (one normalised velocity per controlled agent)");
  const float* p = a.data();
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (!std::isfinite(p[2 * k]) || !std::isfinite(p[2 * k + 1]))
      throw py::value_error("action " + std::to_string(k) + " is not finite (NaN or infinity); actions are in [-1, 1]");
    out[k] = {p[2 * k], p[2 * k + 1]};
  }
}

Eigen::MatrixXf read_observations(const py::handle& obs, int dim, bool& single) {
  const auto a = numeric<float>(obs, "obs");
  single = a.ndim() == 1;
  if (!((a.ndim() == 1 && a.shape(0) == dim) || (a.ndim() == 2 && a.shape(1) == dim)))
    throw py::value_error("obs has shape " + shape_str(a) + "; this policy expects (" + std::to_string(dim) +
                          ",) or (B, " + std::to_string(dim) + ")");
  const Eigen::Index B = single ? 1 : a.shape(0);
  Eigen::MatrixXf m(dim, B);
  const float* p = a.data();
  for (Eigen::Index b = 0; b < B; ++b)
    for (int i = 0; i < dim; ++i) {
      const float v = p[b * dim + i];
      if (!std::isfinite(v))
        throw py::value_error("obs[" + std::to_string(b) + ", " + std::to_string(i) + "] is not finite");
      m(i, b) = v;
    }
  return m;
}

py::array_t<double> to_array(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::array_t<bool> to_bool_array(const std::vector<char>& v) {
  py::array_t<bool> a(static_cast<py::ssize_t>(v.size()));
  for (std::size_t k = 0; k < v.size(); ++k) a.mutable_data()[k] = v[k] != 0;
  return a;
}

py::list events_list(std::span<const AuditEvent> events) {
  py::list l;
  for (const AuditEvent& e : events) l.append(py::make_tuple(e.step, e.t, e.a, e.b, e.distance));
  return l;
}

py::list contacts_list(std::span<const Contact> contacts) {
  py::list l;
  for (const Contact& c : contacts) l.append(py::make_tuple(c.step, c.t, c.a, c.b, c.depth));
  return l;
}

py::array_t<double> positions_array(const World& world, bool velocity) {
  const int n = world.num_agents();
  py::array_t<double> a({n, 2});
  double* p = a.mutable_data();
  for (int i = 0; i < n; ++i) {
    const Vec2 v = velocity ? world.states()[i].velocity : world.states()[i].position;
    p[2 * i] = v.x;
    p[2 * i + 1] = v.y;
  }
  return a;
}

py::array_t<int> agent_ids(const World& world) {
  py::array_t<int> a(world.num_agents());
  for (int i = 0; i < world.num_agents(); ++i) a.mutable_data()[i] = world.agents()[i].id;
  return a;
}

py::list agents_list(const World& world) {
  py::list l;
  for (const AgentDef& a : world.agents()) {
    l.append(py::dict("id"_a = a.id, "role"_a = a.role, "start"_a = py::make_tuple(a.start.x, a.start.y),
                      "goal"_a = py::make_tuple(a.goal.x, a.goal.y), "radius"_a = a.radius, "v_pref"_a = a.v_pref,
                      "controller"_a = a.controller, "visible"_a = a.visible, "comfort_distance"_a = a.comfort_distance,
                      "group"_a = a.group));
  }
  return l;
}

py::array_t<bool> active_array(const World& world) {
  py::array_t<bool> a(world.num_agents());
  for (int i = 0; i < world.num_agents(); ++i) a.mutable_data()[i] = world.states()[i].active;
  return a;
}

py::array_t<bool> reached_array(const World& world) {
  py::array_t<bool> a(world.num_agents());
  for (int i = 0; i < world.num_agents(); ++i) a.mutable_data()[i] = world.states()[i].reached;
  return a;
}

py::object json_to_python(const nlohmann::json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

TrajectorySet trajectories_from_arrays(const py::handle& positions, const py::handle& radii, double time_step,
                                       int episode) {
  if (!(std::isfinite(time_step) && time_step > 0)) throw py::value_error("time_step must be finite and > 0 (s)");
  const auto p = numeric<double>(positions, "positions");
  if (p.ndim() != 3 || p.shape(2) != 2)
    throw py::value_error("positions has shape " + shape_str(p) + "; expected (steps, agents, 2) in m");
  const auto r = numeric<double>(radii, "radii");
  const py::ssize_t steps = p.shape(0), n = p.shape(1);
  if (r.ndim() != 1 || r.shape(0) != n)
    throw py::value_error("radii has shape " + shape_str(r) + "; expected (" + std::to_string(n) + ",), one per agent");
  TrajectorySet set;
  const double* x = p.data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const double rad = r.data()[i];
    if (!(std::isfinite(rad) && rad > 0))
      throw py::value_error("radii[" + std::to_string(i) + "] must be finite and > 0 (m)");
    AgentTrajectory t;
    t.episode = episode;
    t.agent = static_cast<int>(i);
    t.radius = rad;
    for (py::ssize_t k = 0; k < steps; ++k) {
      const double px = x[(k * n + i) * 2], py_ = x[(k * n + i) * 2 + 1];
      if (std::isnan(px) && std::isnan(py_)) continue;  // absent at this step
      if (!std::isfinite(px) || !std::isfinite(py_))
        throw py::value_error("positions[" + std::to_string(k) + ", " + std::to_string(i) +
                              "] is not finite; NaN in both coordinates marks an absent agent");
      t.points.push_back({static_cast<int>(k), static_cast<double>(k) * time_step, {px, py_}, {}});
    }
    if (!t.points.empty()) t.goal = t.points.back().position;
    set.trajectories.push_back(std::move(t));
  }
  return set;
}

std::vector<Obstacle> obstacles_from_python(const py::handle& obstacles) {
  if (obstacles.is_none()) return {};
  if (py::isinstance<py::str>(obstacles) || py::hasattr(obstacles, "__fspath__"))
    return load_scene(py::module_::import("os").attr("fspath")(obstacles).cast<std::string>()).obstacles;
  if (!py::isinstance<py::sequence>(obstacles))
    throw py::type_error("obstacles must be None, a scene file path or a list of (k, 2) vertex arrays");
  std::vector<Obstacle> out;
  int k = 0;
  for (const py::handle& h : obstacles) {
    const auto v = numeric<double>(h, "obstacles[" + std::to_string(k) + "]");
    if (v.ndim() != 2 || v.shape(1) != 2 || v.shape(0) < 2)
      throw py::value_error("obstacles[" + std::to_string(k) + "] has shape " + shape_str(v) +
                            "; expected (2, 2) for a segment or (k >= 3, 2) for a convex polygon (m)");
    Obstacle o;
    o.kind = v.shape(0) == 2 ? Obstacle::Kind::Segment : Obstacle::Kind::Polygon;
    for (py::ssize_t j = 0; j < v.shape(0); ++j) {
      const Vec2 p{v.data()[2 * j], v.data()[2 * j + 1]};
      if (!is_finite(p)) throw py::value_error("obstacles[" + std::to_string(k) + "] has a non-finite vertex");
      o.vertices.push_back(p);
    }
    if (o.kind == Obstacle::Kind::Polygon) {
      const std::size_t m = o.vertices.size();
      for (std::size_t j = 0; j < m; ++j) {
        const Vec2 a = o.vertices[j], b = o.vertices[(j + 1) % m], c = o.vertices[(j + 2) % m];
        if ((b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x) <= 0)
          throw py::value_error("obstacles[" + std::to_string(k) +
                                "] is not a convex counter-clockwise polygon (vertices in counter-clockwise order, "
                                "no three in a line)");
      }
    }
    out.push_back(std::move(o));
    ++k;
  }
  return out;
}

py::dict trajectory_columns(const TrajectorySet& set) {
  std::size_t rows = 0;
  for (const AgentTrajectory& t : set.trajectories) rows += t.points.size();
  const auto n = static_cast<py::ssize_t>(rows);
  py::array_t<int> episode(n), agent(n), step(n), group(n);
  py::array_t<double> t(n), x(n), y(n), vx(n), vy(n), gx(n), gy(n), radius(n);
  std::size_t r = 0;
  for (const AgentTrajectory& tr : set.trajectories)
    for (const TrajectoryPoint& p : tr.points) {
      episode.mutable_data()[r] = tr.episode;
      agent.mutable_data()[r] = tr.agent;
      step.mutable_data()[r] = p.step;
      group.mutable_data()[r] = tr.group;
      t.mutable_data()[r] = p.t;
      x.mutable_data()[r] = p.position.x;
      y.mutable_data()[r] = p.position.y;
      vx.mutable_data()[r] = p.velocity.x;
      vy.mutable_data()[r] = p.velocity.y;
      gx.mutable_data()[r] = tr.goal.x;
      gy.mutable_data()[r] = tr.goal.y;
      radius.mutable_data()[r] = tr.radius;
      ++r;
    }
  py::dict d("episode"_a = episode, "agent"_a = agent, "step"_a = step, "t"_a = t, "x"_a = x, "y"_a = y, "vx"_a = vx,
             "vy"_a = vy, "goal_x"_a = gx, "goal_y"_a = gy, "radius"_a = radius);
  if (set.has_group) d["group"] = group;
  return d;
}

}  // namespace cg::python
