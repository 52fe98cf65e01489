#include "learning/policy.h"

#include <charconv>
#include <cmath>
#include <stdexcept>

#include "sim/util/errors.h"

namespace cg::learn {

nn::ObsSpec network_obs(const ObsSpec& spec) {
  nn::ObsSpec o;
  o.state_dim = spec.state_dim();
  o.window_len = spec.window_len();
  o.window_dim = spec.window_len() > 0 ? ObsSpec::kTuple : 0;
  return o;
}

nn::ActorCriticDef actor_critic_def(const TrainConfig& cfg) {
  nn::ActorCriticDef d;
  d.obs = network_obs(cfg.obs_spec());
  d.action_dim = 2;
  d.lstm_hidden = cfg.recurrent() ? cfg.lstm_hidden : 0;
  d.hidden.assign(cfg.policy_hidden.begin(), cfg.policy_hidden.end());
  d.activation = nn::Activation::Tanh;
  d.init_log_std = cfg.init_log_std;
  d.critic = cfg.critic;
  return d;
}

namespace {
/// The policy checkpoint's format version (header 'version'); see policy.h.
constexpr int kPolicyVersion = 2;
/// Returns are normalised without clipping: a return 10 std from the mean is a real target.
nn::RunningNorm make_return_norm() { return nn::RunningNorm(1, 1e30, 1e-8); }
}  // namespace

NavPolicy::NavPolicy(const TrainConfig& cfg)
    : algo_(cfg.algo),
      spec_(cfg.obs_spec()),
      net_(actor_critic_def(cfg), cfg.seed),
      norm_(spec_.dim(), 10.0, 1e-8),
      normalize_returns_(cfg.normalize_returns),
      return_norm_(make_return_norm()) {}

NavPolicy::NavPolicy(Algo algo, const ObsSpec& spec, const nn::ActorCriticDef& def, bool normalize_returns)
    : algo_(algo),
      spec_(spec),
      net_(def, 0),
      norm_(spec.dim(), 10.0, 1e-8),
      normalize_returns_(normalize_returns),
      return_norm_(make_return_norm()) {}

void NavPolicy::normalize(const Eigen::MatrixXf& raw, Eigen::MatrixXf& out) const { norm_.normalize<float>(raw, out); }

void NavPolicy::to_return_units(Eigen::MatrixXf& v) const {
  if (!normalize_returns_) return;
  const auto mean = static_cast<float>(return_norm_.mean()(0));
  const auto std = static_cast<float>(std::sqrt(return_norm_.var()(0) + 1e-8));
  v.array() = v.array() * std + mean;
}

void NavPolicy::to_value_units(Eigen::RowVectorXf& r) const {
  if (!normalize_returns_) return;
  const auto mean = static_cast<float>(return_norm_.mean()(0));
  const auto std = static_cast<float>(std::sqrt(return_norm_.var()(0) + 1e-8));
  r.array() = (r.array() - mean) / std;
}

void NavPolicy::save(nn::Checkpoint& ckpt) const {
  ckpt.set("format", "crowdgail-policy");
  ckpt.set("version", std::to_string(kPolicyVersion));
  ckpt.set("value.normalize_returns", normalize_returns_ ? "1" : "0");
  ckpt.set("algo", to_string(algo_));
  ckpt.set("obs.stage", std::to_string(spec_.stage));
  ckpt.set("obs.window", std::to_string(spec_.window));
  ckpt.set("obs.neighbours", std::to_string(spec_.neighbours));
  ckpt.set("obs.goal_relative", spec_.goal_relative ? "1" : "0");
  ckpt.set("obs.recurrent", spec_.recurrent ? "1" : "0");
  ckpt.set("obs.time", spec_.time ? "1" : "0");
  ckpt.set("obs.goal_frame", spec_.goal_frame ? "1" : "0");
  ckpt.set("obs.neighbour_velocity", spec_.neighbour_velocity ? "1" : "0");
  if (spec_.neighbour_ttc) ckpt.set("obs.neighbour_ttc", "1");  // absent = 0: earlier files read the same
  if (spec_.own_speed) ckpt.set("obs.own_speed", "1");  // absent = 0
  if (spec_.residual) ckpt.set("obs.residual", "1");    // absent = 0
  if (spec_.residual_steer) ckpt.set("obs.residual_steer", "1");  // absent = 0
  if (spec_.speed_headroom != 1.0) ckpt.set("obs.speed_headroom", shortest_text(spec_.speed_headroom));  // absent = 1
  for (const auto& [k, v] : net_.describe()) ckpt.set("net." + k, v);
  ckpt.put<float>("policy.params", net_.params());
  norm_.save(ckpt, "policy.norm");
  return_norm_.save(ckpt, "value.return_norm");
}

void NavPolicy::save(const std::string& path) const {
  nn::Checkpoint ckpt;
  save(ckpt);
  nn::save_checkpoint(path, ckpt);
}

namespace {

int header_int(const nn::Checkpoint& c, const std::string& key, int lo, int hi, const std::string& path) {
  const std::string* v = c.find(key);
  if (!v) throw InputError({path, 0, 0}, "not a crowdgail policy: header has no '" + key + "'");
  try {
    size_t used = 0;
    const long x = std::stol(*v, &used);
    if (used != v->size() || x < lo || x > hi) throw std::out_of_range(key);
    return static_cast<int>(x);
  } catch (const std::exception&) {
    throw InputError({path, 0, 0}, "header '" + key + "' = '" + *v + "' is not an integer from " + std::to_string(lo) +
                                       " to " + std::to_string(hi));
  }
}

std::vector<nn::Index> header_sizes(const nn::Checkpoint& c, const std::string& key, const std::string& path) {
  const std::string* v = c.find(key);
  if (!v) throw InputError({path, 0, 0}, "header has no '" + key + "'");
  std::vector<nn::Index> out;
  size_t start = 0;
  while (start <= v->size()) {
    const size_t comma = v->find(',', start);
    const std::string part = v->substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    try {
      size_t used = 0;
      const long x = std::stol(part, &used);
      if (used != part.size() || x < 1 || x > 4096) throw std::out_of_range(part);
      out.push_back(x);
    } catch (const std::exception&) {
      throw InputError({path, 0, 0}, "header '" + key + "' = '" + *v + "' is not a list of layer sizes");
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (out.empty() || out.size() > 8) throw InputError({path, 0, 0}, "header '" + key + "' has no layer sizes");
  return out;
}

}  // namespace

void NavPolicy::require_version(const nn::Checkpoint& ckpt, const std::string& path) {
  const std::string* version = ckpt.find("version");
  if (!version || *version != std::to_string(kPolicyVersion))
    throw InputError({path, 0, 0}, "policy checkpoint version " + (version ? *version : std::string("1")) +
                                       "; this crowdgail reads version " + std::to_string(kPolicyVersion) +
                                       " only (version 1 trained its value head through the actor's LSTM): "
                                       "retrain the model");
}

NavPolicy NavPolicy::load(const std::string& path) {
  const nn::Checkpoint ckpt = nn::load_checkpoint(path);
  const std::string* format = ckpt.find("format");
  if (!format || *format != "crowdgail-policy")
    throw InputError({path, 0, 0}, "not a crowdgail policy checkpoint (header 'format' is missing or wrong)");
  require_version(ckpt, path);
  const std::string* algo_name = ckpt.find("algo");
  if (!algo_name) throw InputError({path, 0, 0}, "header has no 'algo'");
  Algo algo;
  try {
    algo = parse_algo(*algo_name);
  } catch (const std::invalid_argument& e) {
    throw InputError({path, 0, 0}, e.what());
  }
  ObsSpec spec;
  spec.stage = header_int(ckpt, "obs.stage", 1, 3, path);
  spec.window = header_int(ckpt, "obs.window", 1, 64, path);
  spec.neighbours = header_int(ckpt, "obs.neighbours", 0, 64, path);
  spec.goal_relative = header_int(ckpt, "obs.goal_relative", 0, 1, path) == 1;
  spec.recurrent = header_int(ckpt, "obs.recurrent", 0, 1, path) == 1;
  // Policies saved before the option existed kept t (the paper's tuple).
  spec.time = !ckpt.find("obs.time") || header_int(ckpt, "obs.time", 0, 1, path) == 1;
  spec.goal_frame = ckpt.find("obs.goal_frame") && header_int(ckpt, "obs.goal_frame", 0, 1, path) == 1;
  spec.neighbour_velocity =
      ckpt.find("obs.neighbour_velocity") && header_int(ckpt, "obs.neighbour_velocity", 0, 1, path) == 1;
  spec.neighbour_ttc = ckpt.find("obs.neighbour_ttc") && header_int(ckpt, "obs.neighbour_ttc", 0, 1, path) == 1;
  spec.own_speed = ckpt.find("obs.own_speed") && header_int(ckpt, "obs.own_speed", 0, 1, path) == 1;
  spec.residual = ckpt.find("obs.residual") && header_int(ckpt, "obs.residual", 0, 1, path) == 1;
  spec.residual_steer =
      ckpt.find("obs.residual_steer") && header_int(ckpt, "obs.residual_steer", 0, 1, path) == 1;
  if (const std::string* h = ckpt.find("obs.speed_headroom")) {
    double x = 0.0;
    const auto r = std::from_chars(h->data(), h->data() + h->size(), x);
    if (r.ec != std::errc() || r.ptr != h->data() + h->size() || !(x >= 1.0 && x <= ObsSpec::kMaxSpeedHeadroom))
      throw InputError({path, 0, 0}, "header 'obs.speed_headroom' = '" + *h + "' is not a number from 1 to " +
                                         shortest_text(ObsSpec::kMaxSpeedHeadroom));
    spec.speed_headroom = x;
  }
  if (spec.goal_frame && !spec.goal_relative)
    throw InputError({path, 0, 0}, "header obs.goal_frame = 1 needs obs.goal_relative = 1");
  if (spec.residual_steer && !(spec.residual && spec.goal_frame))
    throw InputError({path, 0, 0}, "header obs.residual_steer = 1 needs obs.residual = 1 and obs.goal_frame = 1");
  nn::ActorCriticDef def;
  def.obs = network_obs(spec);
  def.action_dim = header_int(ckpt, "net.action_dim", 1, 16, path);
  def.lstm_hidden = header_int(ckpt, "net.lstm_hidden", 0, 1024, path);
  def.hidden = header_sizes(ckpt, "net.hidden", path);
  const std::string* act = ckpt.find("net.activation");
  def.activation = act && *act == "relu" ? nn::Activation::ReLU : nn::Activation::Tanh;
  const std::string* critic = ckpt.find("net.critic");
  def.critic = critic && *critic == "detached" ? nn::CriticInput::Detached : nn::CriticInput::OwnLstm;
  if (def.action_dim != 2)
    throw InputError({path, 0, 0},
                     "policy has action_dim " + std::to_string(def.action_dim) + "; crowdgail policies have 2");
  if (spec.recurrent != (def.lstm_hidden > 0))
    throw InputError({path, 0, 0}, "header says recurrent=" + std::to_string(spec.recurrent) +
                                       " but lstm_hidden=" + std::to_string(def.lstm_hidden));
  NavPolicy p(algo, spec, def, header_int(ckpt, "value.normalize_returns", 0, 1, path) == 1);
  // The file's description of the network must be exactly the one we rebuilt.
  std::vector<std::pair<std::string, std::string>> expected;
  for (const auto& [k, v] : p.net_.describe()) expected.emplace_back("net." + k, v);
  nn::require_header(ckpt, expected, path);
  nn::read_array<float>(ckpt, "policy.params", p.net_.size(), p.net_.params(), path);
  for (Eigen::Index i = 0; i < p.net_.params().size(); ++i)
    if (!std::isfinite(p.net_.params()[i]))
      throw InputError({path, 0, 0}, "policy parameters contain a non-finite value");
  p.norm_.load(ckpt, "policy.norm", path);
  p.return_norm_.load(ckpt, "value.return_norm", path);
  return p;
}

}  // namespace cg::learn
