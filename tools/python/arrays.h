#pragma once
// numpy <-> engine conversions of the Python module, each checking shape, dtype and
// finiteness before anything reaches the engine (a bad array is a ValueError or TypeError
// naming what was expected, never a crash).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <span>
#include <vector>

#include <Eigen/Dense>
#include <nlohmann/json_fwd.hpp>

#include "sim/audit.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/world.h"

namespace cg::python {

namespace py = pybind11;

/// `action` as float32 of shape (envs, c, 2) (without the envs axis when envs == 1),
/// finite; into out (envs * c), row-major. controlled = () also takes None.
void read_actions(const py::handle& action, int envs, int c, std::vector<Vec2>& out, bool vec = false);
/// obs (dim,) or (B, dim), finite, into a dim x B matrix; `single` tells which it was.
Eigen::MatrixXf read_observations(const py::handle& obs, int dim, bool& single);

py::array_t<double> to_array(const std::vector<double>& v);
py::array_t<bool> to_bool_array(const std::vector<char>& v);
/// [(step, t, a, b, distance)] (b < 0: obstacle -1 - b, sim/audit.h).
py::list events_list(std::span<const AuditEvent> events);
/// [(step, t, a, b, depth)].
py::list contacts_list(std::span<const Contact> contacts);

/// (n, 2) float64 positions (m) or velocities (m/s) of every agent.
py::array_t<double> positions_array(const World& world, bool velocity);
py::array_t<int> agent_ids(const World& world);
py::list agents_list(const World& world);
py::array_t<bool> active_array(const World& world);
py::array_t<bool> reached_array(const World& world);

/// The JSON value as Python dicts, lists, numbers and strings.
py::object json_to_python(const nlohmann::json& j);

/// positions (steps, agents, 2) float (NaN rows: the agent is absent at that step), radii
/// (agents,) > 0 -> one episode of trajectories, step k at t = k * time_step (s).
TrajectorySet trajectories_from_arrays(const py::handle& positions, const py::handle& radii, double time_step,
                                       int episode);
/// None; a scene file path (its obstacles); or a list of (k, 2) vertex arrays: k = 2 a
/// segment, k >= 3 a convex counter-clockwise polygon (m).
std::vector<Obstacle> obstacles_from_python(const py::handle& obstacles);
/// The columns of a trajectory file as a dict of numpy arrays (episode, agent, step, t, x, y,
/// vx, vy, goal_x, goal_y, radius[, group]).
py::dict trajectory_columns(const TrajectorySet& set);

}  // namespace cg::python
