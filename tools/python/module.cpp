// crowdgail._core: the C++ engine for Python (docs/python.md). Env (Gymnasium's API),
// VecEnv (many episodes stepped in C++ threads), the audit on arrays, trajectory files and
// trained policies. Every array crossing the boundary is checked (shape, dtype, finite)
// before it reaches the engine; C++ errors become Python exceptions with the same message
// (InputError -> crowdgail.InputError, a ValueError, with .file, .line, .column).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <filesystem>

#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "learning/config.h"
#include "learning/policy.h"
#include "sim/audit.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "tools/python/arrays.h"
#include "tools/python/step_env.h"
#include "tools/python/vec_env.h"

namespace py = pybind11;
using namespace py::literals;
using namespace cg;
using namespace cg::python;

namespace {

/// A trained policy: act(obs) gives the mean action (or a sample), as the rollouts do.
class PyPolicy {
 public:
  PyPolicy(learn::NavPolicy policy, std::uint64_t seed) : policy_(std::move(policy)), rng_(seed) {}

  /// obs: (dim,) or (B, dim) -> actions (2,) or (B, 2), float32, in the observation's frame:
  /// the network's mean (or a sample) as it computes it. Env.step clips it to the unit disc
  /// and rotates it back exactly as learn::run_task does, so env.step(policy.act(obs)) is
  /// the C++ rollout (clipping here, in double, and rounding to float32 would not be).
  py::array_t<float> act(const py::object& obs, bool deterministic) {
    const int dim = policy_.spec().dim();
    bool single = false;
    Eigen::MatrixXf raw = read_observations(obs, dim, single);
    if (raw.cols() == 0) return py::array_t<float>(std::vector<py::ssize_t>{0, 2});
    policy_.normalize(raw, normed_);
    auto& net = policy_.net();
    Eigen::MatrixXf act = net.mean(normed_);
    if (!deterministic) {
      net.sample(act, rng_, sample_);
      act = sample_;
    }
    const auto B = act.cols();
    py::array_t<float> out(single ? std::vector<py::ssize_t>{2} : std::vector<py::ssize_t>{B, 2});
    float* o = out.mutable_data();
    for (Eigen::Index b = 0; b < B; ++b) {
      o[2 * b] = act(0, b);
      o[2 * b + 1] = act(1, b);
    }
    return out;
  }
  const learn::NavPolicy& policy() const { return policy_; }

 private:
  learn::NavPolicy policy_;
  nn::Rng rng_;
  Eigen::MatrixXf normed_, sample_;
};

/// The learner layouts by name, and a trained policy's own.
EnvConfig layout_config(const py::object& observation) {
  EnvConfig c;
  learn::Algo algo;
  if (py::isinstance<py::str>(observation)) {
    const std::string name = observation.cast<std::string>();
    if (name == "crowdnav") {
      c.layout = ObsLayout::CrowdNav;
      return c;
    }
    if (name != "memorygail" && name != "crowdgail")
      throw std::invalid_argument("observation '" + name +
                                  "': allowed are memorygail, crowdgail, crowdnav, or a policy from load_policy()");
    algo = learn::parse_algo(name);
    c.spec = learn::default_config(algo).obs_spec();
  } else if (py::isinstance<PyPolicy>(observation)) {
    const learn::NavPolicy& policy = observation.cast<const PyPolicy&>().policy();
    // The env scales actions by the scene agents' own v_pref, as PolicyController does, and
    // refuses what PolicyController refuses: a policy whose action unit is v_pref x headroom.
    if (policy.spec().speed_headroom != 1.0)
      throw std::invalid_argument("observation: this policy has speed_headroom " +
                                  learn::shortest_text(policy.spec().speed_headroom) +
                                  " (its actions' unit is that many times v_pref); the env applies actions in units "
                                  "of the scene's v_pref, so only policies with speed_headroom 1 are allowed; run it "
                                  "with `crowdgail rollout` or `crowdgail eval`");
    algo = policy.algo();
    c.spec = policy.spec();
  } else {
    throw py::type_error("observation must be 'memorygail', 'crowdgail', 'crowdnav' or a policy from load_policy()");
  }
  const learn::TrainConfig t = learn::default_config(algo);
  c.learner_comfort_coef = t.comfort_coef;
  c.learner_collision_penalty = t.collision_penalty;
  return c;
}

std::shared_ptr<const Scene> load_shared_scene(const std::string& path) {
  return std::make_shared<const Scene>(load_scene(path));
}

EnvConfig make_config(const py::object& observation, std::vector<int> controlled, bool audit,
                      std::optional<double> comfort, const std::string& expert) {
  EnvConfig c = layout_config(observation);
  c.controlled = std::move(controlled);
  c.audit = audit;
  c.comfort_override = comfort;
  c.expert_override = expert;
  return c;
}

std::uint64_t checked_seed(std::int64_t seed) {
  if (seed < 0 || seed > std::numeric_limits<int>::max())
    throw std::invalid_argument("seed " + std::to_string(seed) +
                                " is not allowed; seeds (episode ids) lie in 0..2147483647");
  return static_cast<std::uint64_t>(seed);
}

/// One environment: Gymnasium's Env API over a StepEnv.
class PyEnv {
 public:
  PyEnv(const std::filesystem::path& scene_path, std::int64_t seed, std::vector<int> controlled,
        const py::object& observation, bool audit, std::optional<double> comfort, const std::string& expert)
      : env_(load_shared_scene(scene_path.string()),
             make_config(observation, std::move(controlled), audit, comfort, expert)),
        next_seed_(checked_seed(seed)) {
    env_.reset(next_seed_);  // fixes the observation shape; reset() then runs episode `seed` afresh
  }

  py::tuple reset(std::optional<std::int64_t> seed) {
    if (seed) next_seed_ = checked_seed(*seed);
    env_.reset(next_seed_);
    next_seed_ = env_.seed() + 1;  // the next episode, as `expert --episodes N --seed S` runs them
    py::dict info;
    info["episode"] = env_.seed();
    info["collisions"] = events_list(env_.audit().collisions);  // the audit of step 0, the start
    info["comfort"] = events_list(env_.audit().comfort_violations);
    return py::make_tuple(observation(), info);
  }

  py::tuple step(const py::object& action) {
    const int c = static_cast<int>(env_.config().controlled.size());
    read_actions(action, 1, c, actions_);
    env_.step(actions_, out_);
    double reward = 0.0;
    for (double r : out_.rewards) reward += r;
    py::dict info("rewards"_a = to_array(out_.rewards), "agent_done"_a = to_bool_array(out_.agent_done),
                  "collisions"_a = events_list(out_.collisions), "comfort"_a = events_list(out_.comfort),
                  "contacts"_a = contacts_list(out_.contacts), "episode"_a = env_.seed());
    return py::make_tuple(observation(), reward, out_.terminated, out_.truncated, info);
  }

  py::array_t<float> observation() const {
    std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(env_.config().controlled.size())};
    for (int d : env_.obs_shape()) shape.push_back(d);
    py::array_t<float> obs(shape);
    env_.observe(std::span<float>(obs.mutable_data(), static_cast<std::size_t>(obs.size())));
    return obs;
  }

  const StepEnv& env() const { return env_; }

 private:
  StepEnv env_;
  std::uint64_t next_seed_;
  std::vector<Vec2> actions_;
  StepOutcome out_;
};

/// Many environments stepped in C++ threads (the GIL released), Gymnasium's vector API.
class PyVecEnv {
 public:
  PyVecEnv(const std::filesystem::path& scene_path, int num_envs, std::int64_t seed, int threads,
           std::vector<int> controlled, const py::object& observation, bool audit, std::optional<double> comfort,
           const std::string& expert)
      : env_(load_shared_scene(scene_path.string()),
             make_config(observation, std::move(controlled), audit, comfort, expert), num_envs, checked_seed(seed),
             threads),
        seed_(checked_seed(seed)) {}

  py::tuple reset(std::optional<std::int64_t> seed) {
    if (seed) seed_ = checked_seed(*seed);
    py::array_t<float> obs(obs_shape());
    {
      py::gil_scoped_release release;
      env_.reset(seed_, obs.mutable_data());
    }
    py::array_t<std::int64_t> episode(env_.num_envs());
    for (int e = 0; e < env_.num_envs(); ++e) episode.mutable_data()[e] = static_cast<std::int64_t>(env_.env(e).seed());
    py::dict info;
    info["episode"] = episode;
    return py::make_tuple(obs, info);
  }

  py::tuple step(const py::object& action) {
    const int E = env_.num_envs(), c = env_.controlled();
    read_actions(action, E, c, actions_, true);
    py::array_t<float> obs(obs_shape()), final_obs(obs_shape());
    py::array_t<double> rewards({E, c});
    py::array_t<bool> terminated(E), truncated(E);
    py::array_t<std::int64_t> episode(E);
    py::array_t<std::int32_t> collisions(E), comfort(E);
    VecStepBuffers b{obs.mutable_data(),        final_obs.mutable_data(), rewards.mutable_data(),
                     terminated.mutable_data(), truncated.mutable_data(), episode.mutable_data(),
                     collisions.mutable_data(), comfort.mutable_data()};
    std::fill(b.final_obs, b.final_obs + final_obs.size(), 0.0f);
    {
      py::gil_scoped_release release;
      env_.step(actions_, b);
    }
    py::array_t<double> reward(E);
    py::array_t<bool> ended(E);
    for (int e = 0; e < E; ++e) {
      double r = 0.0;
      for (int k = 0; k < c; ++k) r += b.rewards[e * c + k];
      reward.mutable_data()[e] = r;
      ended.mutable_data()[e] = b.terminated[e] || b.truncated[e];
    }
    py::dict info("rewards"_a = rewards, "episode"_a = episode, "collisions"_a = collisions, "comfort"_a = comfort,
                  "final_observation"_a = final_obs, "_final_observation"_a = ended);
    return py::make_tuple(obs, reward, terminated, truncated, info);
  }

  std::vector<py::ssize_t> obs_shape() const {
    std::vector<py::ssize_t> s{env_.num_envs(), env_.controlled()};
    for (int d : env_.obs_shape()) s.push_back(d);
    return s;
  }
  const VecStepEnv& env() const { return env_; }

 private:
  VecStepEnv env_;
  std::uint64_t seed_;
  std::vector<Vec2> actions_;
};

py::dict spec_dict(const learn::ObsSpec& s) {
  return py::dict("stage"_a = s.stage, "window"_a = s.window, "neighbours"_a = s.neighbours,
                  "goal_relative"_a = s.goal_relative, "recurrent"_a = s.recurrent, "time"_a = s.time,
                  "goal_frame"_a = s.goal_frame, "neighbour_velocity"_a = s.neighbour_velocity, "dim"_a = s.dim());
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "crowdgail's C++ engine (docs/python.md)";
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      py::object err = py::reinterpret_borrow<py::object>(input_error.ptr())(e.what());
      err.attr("file") = e.where().file;
      err.attr("line") = e.where().line;
      err.attr("column") = e.where().column;
      PyErr_SetObject(input_error.ptr(), err.ptr());
    } catch (const std::logic_error& e) {
      // std::invalid_argument (and its kin) are ValueErrors already; a call out of order is not.
      if (dynamic_cast<const std::invalid_argument*>(&e) || dynamic_cast<const std::domain_error*>(&e) ||
          dynamic_cast<const std::length_error*>(&e))
        PyErr_SetString(PyExc_ValueError, e.what());
      else if (dynamic_cast<const std::out_of_range*>(&e)) PyErr_SetString(PyExc_IndexError, e.what());
      else PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });

  py::class_<PyEnv>(m, "Env", py::dynamic_attr())
      .def(py::init<const std::filesystem::path&, std::int64_t, std::vector<int>, const py::object&, bool,
                    std::optional<double>, const std::string&>(),
           py::arg("scene_path"), py::kw_only(), py::arg("seed") = 0, py::arg("controlled") = std::vector<int>{0},
           py::arg("observation") = "memorygail", py::arg("audit") = true, py::arg("comfort") = py::none(),
           py::arg("expert") = "")
      .def("reset", &PyEnv::reset, py::kw_only(), py::arg("seed") = py::none())
      .def("step", &PyEnv::step, py::arg("action"))
      .def(
          "positions", [](const PyEnv& e) { return positions_array(e.env().world(), false); },
          "(n, 2) float64: every agent's position (m)")
      .def(
          "velocities", [](const PyEnv& e) { return positions_array(e.env().world(), true); },
          "(n, 2) float64: every agent's velocity (m/s)")
      .def("agent_ids", [](const PyEnv& e) { return agent_ids(e.env().world()); })
      .def(
          "agents", [](const PyEnv& e) { return agents_list(e.env().world()); },
          "the agents' definitions: list of dicts (id, role, start, goal, radius, v_pref, controller, visible)")
      .def(
          "active", [](const PyEnv& e) { return active_array(e.env().world()); }, "(n,) bool")
      .def(
          "reached", [](const PyEnv& e) { return reached_array(e.env().world()); }, "(n,) bool")
      .def(
          "audit_report", [](const PyEnv& e) { return json_to_python(e.env().audit().to_json()); },
          "this episode's audit so far, as `crowdgail audit --json` writes it")
      .def_property_readonly(
          "time", [](const PyEnv& e) { return e.env().world().time(); }, "s since the episode began")
      .def_property_readonly("step_index", [](const PyEnv& e) { return e.env().world().step_index(); })
      .def_property_readonly("episode", [](const PyEnv& e) { return e.env().seed(); })
      .def_property_readonly("num_agents", [](const PyEnv& e) { return e.env().world().num_agents(); })
      .def_property_readonly("controlled", [](const PyEnv& e) { return e.env().config().controlled; })
      .def_property_readonly(
          "obs_shape", [](const PyEnv& e) { return e.env().obs_shape(); },
          "one controlled agent's observation shape (fixed by the first reset)")
      .def_property_readonly("time_step", [](const PyEnv& e) { return e.env().scene().time_step; })
      .def_property_readonly("time_limit", [](const PyEnv& e) { return e.env().scene().time_limit; })
      .def_property_readonly("scene_name", [](const PyEnv& e) { return e.env().scene().name; });

  py::class_<PyVecEnv>(m, "VecEnv", py::dynamic_attr())
      .def(py::init<const std::filesystem::path&, int, std::int64_t, int, std::vector<int>, const py::object&, bool,
                    std::optional<double>, const std::string&>(),
           py::arg("scene_path"), py::arg("num_envs"), py::kw_only(), py::arg("seed") = 0, py::arg("threads") = 0,
           py::arg("controlled") = std::vector<int>{0}, py::arg("observation") = "memorygail", py::arg("audit") = true,
           py::arg("comfort") = py::none(), py::arg("expert") = "")
      .def("reset", &PyVecEnv::reset, py::kw_only(), py::arg("seed") = py::none())
      .def("step", &PyVecEnv::step, py::arg("actions"))
      .def(
          "positions", [](const PyVecEnv& v, int e) { return positions_array(v.env().env(e).world(), false); },
          py::arg("env"))
      .def(
          "velocities", [](const PyVecEnv& v, int e) { return positions_array(v.env().env(e).world(), true); },
          py::arg("env"))
      .def_property_readonly("num_envs", [](const PyVecEnv& v) { return v.env().num_envs(); })
      .def_property_readonly("threads", [](const PyVecEnv& v) { return v.env().threads(); })
      .def_property_readonly("controlled", [](const PyVecEnv& v) { return v.env().env(0).config().controlled; })
      .def_property_readonly("obs_shape", [](const PyVecEnv& v) { return v.env().obs_shape(); });

  py::class_<PyPolicy>(m, "Policy")
      .def("act", &PyPolicy::act, py::arg("obs"), py::arg("deterministic") = true)
      .def_property_readonly("algo", [](const PyPolicy& p) { return std::string(learn::to_string(p.policy().algo())); })
      .def_property_readonly("obs_dim", [](const PyPolicy& p) { return p.policy().spec().dim(); })
      .def_property_readonly("spec", [](const PyPolicy& p) { return spec_dict(p.policy().spec()); });

  m.def(
      "load_policy",
      [](const std::filesystem::path& path, std::uint64_t seed) {
        const std::string model = path.string();
        const bool is_file = model.size() > 5 && model.ends_with(".ckpt");
        return PyPolicy(learn::NavPolicy::load(is_file ? model : model + "/model.ckpt"), seed);
      },
      py::arg("model_dir"), py::arg("seed") = 0,
      "A trained policy (crowdgail train --out DIR, or DIR/model.ckpt); `seed` seeds act(deterministic=False)");

  m.def(
      "audit",
      [](const py::object& positions, const py::object& radii, double comfort, const py::object& obstacles, bool swept,
         double time_step, int episode) {
        const TrajectorySet set = trajectories_from_arrays(positions, radii, time_step, episode);
        const std::vector<Obstacle> obs = obstacles_from_python(obstacles);
        if (!(std::isfinite(comfort) && comfort >= 0))
          throw std::invalid_argument("comfort must be finite and >= 0 (m)");
        return json_to_python(audit_trajectories(set, obs, comfort, swept).to_json());
      },
      py::arg("positions"), py::arg("radii"), py::arg("comfort") = kDefaultComfortDistance,
      py::arg("obstacles") = py::none(), py::kw_only(), py::arg("swept") = true, py::arg("time_step") = 0.25,
      py::arg("episode") = 0);

  m.def(
      "_read_trajectories",
      [](const std::filesystem::path& path) { return trajectory_columns(read_trajectory_csv(path.string())); },
      py::arg("path"));
}
