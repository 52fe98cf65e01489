#include "learning/config.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <variant>

#include <toml++/toml.h>

#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/util/suggest.h"

namespace cg::learn {

namespace {

const std::vector<std::pair<Algo, std::string>>& algo_table() {
  static const std::vector<std::pair<Algo, std::string>> t = {
      {Algo::GailTrpo, "gail-trpo"},    {Algo::GailPpo, "gail-ppo"},    {Algo::GailPpoPadding, "gail-ppo-padding"},
      {Algo::MemoryGail, "memorygail"}, {Algo::CrowdGail, "crowdgail"}, {Algo::Bc, "bc"}};
  return t;
}

const std::vector<std::pair<nn::CriticInput, std::string>>& critic_table() {
  static const std::vector<std::pair<nn::CriticInput, std::string>> t = {{nn::CriticInput::OwnLstm, "own_lstm"},
                                                                         {nn::CriticInput::Detached, "detached"}};
  return t;
}

const std::vector<std::pair<RewardKind, std::string>>& reward_table() {
  static const std::vector<std::pair<RewardKind, std::string>> t = {
      {RewardKind::NegLog1mD, "neg_log_1m_d"}, {RewardKind::LogD, "log_d"}, {RewardKind::Logit, "logit"}};
  return t;
}

std::string number_text(double x) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, x);
  std::string s(buf, r.ptr);
  if (s.find_first_of(".eE") == std::string::npos && s.find("inf") == std::string::npos) s += ".0";
  return s;
}

// One configurable field: its [section] and key, and how to read and print it.
struct Field {
  std::string section, key;
  std::function<void(const toml::node&, const SourcePos&)> read;
  std::function<std::string()> print;
  std::function<bool()> written = [] { return true; };  ///< to_toml leaves the key out when false
};

SourcePos pos_of(const std::string& file, const toml::source_region& r) {
  return {file, static_cast<int>(r.begin.line), static_cast<int>(r.begin.column)};
}

/// A number in [lo, hi], or in [lo, hi) when `why_below` names why hi itself is refused.
Field real(const char* sec, const char* key, double* p, double lo, double hi, const char* why_below = nullptr) {
  return {sec, key,
          [=](const toml::node& n, const SourcePos& at) {
            double v;
            if (n.is_integer()) v = static_cast<double>(n.as_integer()->get());
            else if (n.is_floating_point()) v = n.as_floating_point()->get();
            else throw InputError(at, std::string(key) + " must be a number");
            if (!std::isfinite(v) || v < lo || v > hi || (why_below && v == hi))
              throw InputError(at, std::string(key) + " = " + number_text(v) + " is out of range; allowed: " +
                                       number_text(lo) + (why_below ? " to below " : " to ") + number_text(hi) +
                                       (why_below ? std::string(" (") + why_below + ")" : std::string()));
            *p = v;
          },
          [=] { return number_text(*p); }};
}

template <class I>
Field integer(const char* sec, const char* key, I* p, long long lo, long long hi) {
  return {sec, key,
          [=](const toml::node& n, const SourcePos& at) {
            if (!n.is_integer()) throw InputError(at, std::string(key) + " must be an integer");
            const long long v = n.as_integer()->get();
            if (v < lo || v > hi)
              throw InputError(at, std::string(key) + " = " + std::to_string(v) + " is out of range; allowed: " +
                                       std::to_string(lo) + " to " + std::to_string(hi));
            *p = static_cast<I>(v);
          },
          [=] { return std::to_string(*p); }};
}

Field boolean(const char* sec, const char* key, bool* p) {
  return {sec, key,
          [=](const toml::node& n, const SourcePos& at) {
            if (!n.is_boolean()) throw InputError(at, std::string(key) + " must be true or false");
            *p = n.as_boolean()->get();
          },
          [=] { return std::string(*p ? "true" : "false"); }};
}

Field sizes(const char* sec, const char* key, std::vector<int>* p) {
  return {sec, key,
          [=](const toml::node& n, const SourcePos& at) {
            const toml::array* a = n.as_array();
            if (!a || a->empty() || a->size() > 8)
              throw InputError(at, std::string(key) + " must be an array of 1 to 8 layer sizes, e.g. [64, 64]");
            std::vector<int> v;
            for (const toml::node& e : *a) {
              if (!e.is_integer() || e.as_integer()->get() < 1 || e.as_integer()->get() > 4096)
                throw InputError(at, std::string(key) + " entries must be integers from 1 to 4096");
              v.push_back(static_cast<int>(e.as_integer()->get()));
            }
            *p = v;
          },
          [=] {
            std::string s = "[";
            for (size_t i = 0; i < p->size(); ++i) s += (i ? ", " : "") + std::to_string((*p)[i]);
            return s + "]";
          }};
}

template <class E>
Field choice(const char* sec, const char* key, E* p, const std::vector<std::pair<E, std::string>>& table) {
  return {sec, key,
          [=, &table](const toml::node& n, const SourcePos& at) {
            std::string allowed;
            for (const auto& [e, name] : table) allowed += (allowed.empty() ? "" : ", ") + name;
            if (!n.is_string()) throw InputError(at, std::string(key) + " must be a string; allowed: " + allowed);
            const std::string s = n.as_string()->get();
            for (const auto& [e, name] : table)
              if (name == s) {
                *p = e;
                return;
              }
            throw InputError(at, "unknown " + std::string(key) + " '" + s + "'; allowed: " + allowed);
          },
          [=, &table] {
            for (const auto& [e, name] : table)
              if (e == *p) return "\"" + name + "\"";
            return std::string("\"?\"");
          }};
}

/// `f`, left out of to_toml's text while *p equals `usual` (a key added after models were
/// shipped: their config.toml files, which lack it, read back the same).
template <class T>
Field unless_usual(Field f, const T* p, T usual) {
  f.written = [p, usual] { return *p != usual; };
  return f;
}

std::vector<Field> fields(TrainConfig& c) {
  constexpr double kBig = 1e12;
  return {
      choice("train", "algo", &c.algo, algo_table()),
      integer("train", "seed", &c.seed, 0, std::numeric_limits<long long>::max()),
      integer("train", "total_steps", &c.total_steps, 0, 1000000000000LL),
      integer("train", "steps_per_iter", &c.steps_per_iter, 1, 100000000),
      integer("train", "checkpoint_every", &c.checkpoint_every, 1, 1000000),
      unless_usual(integer("train", "grad_chunk", &c.grad_chunk, 0, 1000000), &c.grad_chunk, 0),
      integer("obs", "window", &c.window, 1, 64),
      integer("obs", "neighbours", &c.neighbours, 0, 64),
      boolean("obs", "goal_relative", &c.goal_relative),
      boolean("obs", "time", &c.time),
      boolean("obs", "goal_frame", &c.goal_frame),
      boolean("obs", "neighbour_velocity", &c.neighbour_velocity),
      unless_usual(boolean("obs", "neighbour_ttc", &c.neighbour_ttc), &c.neighbour_ttc, false),
      unless_usual(real("obs", "speed_headroom", &c.speed_headroom, 1, ObsSpec::kMaxSpeedHeadroom), &c.speed_headroom,
                   1.0),
      unless_usual(boolean("obs", "own_speed", &c.own_speed), &c.own_speed, false),
      unless_usual(boolean("obs", "residual", &c.residual), &c.residual, false),
      unless_usual(boolean("obs", "residual_steer", &c.residual_steer), &c.residual_steer, false),
      sizes("network", "policy_hidden", &c.policy_hidden),
      integer("network", "lstm_hidden", &c.lstm_hidden, 1, 1024),
      sizes("network", "disc_hidden", &c.disc_hidden),
      integer("network", "disc_lstm_hidden", &c.disc_lstm_hidden, 0, 1024),
      real("network", "init_log_std", &c.init_log_std, -10, 2),
      real("ppo", "gamma", &c.gamma, 0, 1, "at 1 the absorbing state's value r / (1 - gamma) is infinite"),
      choice("ppo", "critic", &c.critic, critic_table()),
      boolean("ppo", "normalize_returns", &c.normalize_returns),
      integer("ppo", "value_warmup_epochs", &c.value_warmup_epochs, 0, 1000),
      real("ppo", "gae_lambda", &c.gae_lambda, 0, 1),
      real("ppo", "clip", &c.clip, 0, 10),
      real("ppo", "lr", &c.lr, 0, 1),
      boolean("ppo", "lr_anneal", &c.lr_anneal),
      integer("ppo", "epochs", &c.epochs, 0, 1000),
      integer("ppo", "minibatch", &c.minibatch, 1, 1000000),
      real("ppo", "entropy_coef", &c.entropy_coef, -kBig, kBig),
      real("ppo", "mirror_coef", &c.mirror_coef, 0, kBig),
      real("ppo", "value_coef", &c.value_coef, 0, kBig),
      real("ppo", "max_grad_norm", &c.max_grad_norm, 0, kBig),
      real("trpo", "max_kl", &c.max_kl, 0, 10),
      real("trpo", "cg_damping", &c.cg_damping, 0, kBig),
      real("trpo", "accept_kl_ratio", &c.accept_kl_ratio, 1, 100),
      integer("trpo", "cg_iters", &c.cg_iters, 1, 1000),
      integer("trpo", "line_search_steps", &c.line_search_steps, 1, 100),
      integer("trpo", "value_epochs", &c.value_epochs, 0, 1000),
      real("disc", "lr", &c.disc_lr, 0, 1),
      real("disc", "gp_lambda", &c.gp_lambda, 0, kBig),
      integer("disc", "updates", &c.disc_updates, 0, 1000),
      integer("disc", "batch", &c.disc_batch, 1, 1000000),
      choice("disc", "reward", &c.reward, reward_table()),
      boolean("disc", "absorbing", &c.absorbing),
      unless_usual(boolean("disc", "neighbours", &c.disc_neighbours), &c.disc_neighbours, true),
      boolean("episode", "collision_terminal", &c.collision_terminal),
      unless_usual(boolean("episode", "collision_continues", &c.collision_continues), &c.collision_continues, false),
      real("episode", "collision_penalty", &c.collision_penalty, 0, kBig),
      real("episode", "comfort_coef", &c.comfort_coef, 0, kBig),
      real("episode", "comfort_distance", &c.comfort_distance, -1, 100),
      real("episode", "ttc_coef", &c.ttc_coef, 0, kBig),
      real("episode", "ttc_horizon", &c.ttc_horizon, 0.01, 100),
      unless_usual(real("episode", "same_direction_coef", &c.same_direction_coef, 0, kBig), &c.same_direction_coef,
                   0.0),
      integer("episode", "scene_episodes", &c.scene_episodes, 0, 100000),
      boolean("demos", "mirror", &c.mirror_demos),
      integer("bc", "epochs", &c.bc_epochs, 0, 100000),
      real("bc", "lr", &c.bc_lr, 0, 1),
      real("bc", "gail_coef", &c.bc_coef, 0, 1e6),
      unless_usual(real("bc", "dagger_coef", &c.dagger_coef, 0, 1e6), &c.dagger_coef, 0.0),
      unless_usual(real("bc", "dagger_margin", &c.dagger_margin, 0, 10), &c.dagger_margin, 0.0),
      unless_usual(integer("bc", "dagger_rounds", &c.dagger_rounds, 0, 1000), &c.dagger_rounds, 0),
      unless_usual(integer("bc", "dagger_epochs", &c.dagger_epochs, 1, 100000), &c.dagger_epochs, 20),
      unless_usual(integer("bc", "dagger_samples", &c.dagger_samples, 0, 1000), &c.dagger_samples, 0),
      unless_usual(real("bc", "dagger_noise_scale", &c.dagger_noise_scale, 1e-6, 1), &c.dagger_noise_scale, 1.0),
      unless_usual(integer("bc", "dagger_validation", &c.dagger_validation, 0, 10000), &c.dagger_validation, 0),
      unless_usual(integer("bc", "dagger_validation_seed", &c.dagger_validation_seed, 0, 2000000000),
                   &c.dagger_validation_seed, 200),
  };
}

/// A combination of values validate() rejects, and the TOML keys (section.key) that set it,
/// the one to point at first.
struct Conflict {
  std::string message;
  std::vector<const char*> keys;
};

std::optional<Conflict> first_conflict(const TrainConfig& c) {
  if (c.goal_frame && !c.goal_relative)
    return Conflict{"[obs] goal_frame = true needs goal_relative = true (the frame turns relative vectors)",
                    {"obs.goal_relative", "obs.goal_frame"}};
  if (c.mirror_demos && !c.goal_frame)
    return Conflict{"[demos] mirror = true needs [obs] goal_frame = true (the mirror is the agent's own left and "
                    "right); set [demos] mirror = false with goal_frame = false",
                    {"obs.goal_frame", "demos.mirror"}};
  if (c.scene_episodes > 0 && !c.joint())
    return Conflict{std::string("[episode] scene_episodes needs a joint algorithm (crowdgail): ") + to_string(c.algo) +
                        " replays the other agents from recordings that generated episodes lack",
                    {"episode.scene_episodes", "train.algo"}};
  if (c.residual_steer && !(c.residual && c.goal_frame))
    return Conflict{"[obs] residual_steer = true needs residual = true and goal_frame = true (it steers the "
                    "straight-line reference, whose direction is the goal frame's x)",
                    {"obs.residual", "obs.goal_frame", "obs.residual_steer"}};
  if (c.collision_continues && !c.collision_terminal)
    return Conflict{"[episode] collision_continues = true needs collision_terminal = true (without it a contact "
                    "ends neither the walk nor the return)",
                    {"episode.collision_continues", "episode.collision_terminal"}};
  if (c.dagger_coef > 0 && (c.uses_trpo() || c.algo == Algo::Bc))
    return Conflict{std::string("[bc] dagger_coef > 0 needs a PPO variant (its term is added to PPO's minibatches): ") +
                        to_string(c.algo) + " has none",
                    {"bc.dagger_coef", "train.algo"}};
  if ((c.dagger_coef > 0 || c.dagger_rounds > 0) && (c.residual || c.speed_headroom != 1.0)) {
    const std::string key = c.dagger_coef > 0 ? "dagger_coef" : "dagger_rounds";
    return Conflict{"[bc] " + key + " > 0 labels actions in units of v_pref on the unit disc; [obs] residual = true "
                    "and speed_headroom != 1 change the action's unit: use " + key + " with neither",
                    {c.dagger_coef > 0 ? "bc.dagger_coef" : "bc.dagger_rounds", "obs.residual", "obs.speed_headroom"}};
  }
  if (c.dagger_rounds > 0 && !c.joint())
    return Conflict{std::string("[bc] dagger_rounds > 0 needs crowdgail, the joint variant (the labelling ORCA assumes "
                                "every other agent avoids in turn, which replayed agents do not): ") +
                        to_string(c.algo) + " is not",
                    {"bc.dagger_rounds", "train.algo"}};
  return std::nullopt;
}

}  // namespace

void validate(const TrainConfig& cfg, const SourcePos& where) {
  if (const auto c = first_conflict(cfg)) throw InputError(where, c->message);
}

const char* to_string(Algo a) {
  for (const auto& [e, name] : algo_table())
    if (e == a) return name.c_str();
  return "?";
}

const std::vector<std::string>& algo_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& [e, name] : algo_table()) v.push_back(name);
    return v;
  }();
  return names;
}

Algo parse_algo(const std::string& name) {
  std::string allowed;
  for (const auto& [e, n] : algo_table()) {
    if (n == name) return e;
    allowed += (allowed.empty() ? "" : ", ") + n;
  }
  throw std::invalid_argument("unknown algorithm '" + name + "'; allowed: " + allowed);
}

ObsSpec TrainConfig::obs_spec() const {
  ObsSpec s;
  s.window = window;
  s.neighbours = neighbours;
  s.goal_relative = goal_relative;
  s.time = time;
  s.goal_frame = goal_frame;
  s.neighbour_velocity = neighbour_velocity;
  s.neighbour_ttc = neighbour_ttc;
  s.speed_headroom = speed_headroom;
  s.own_speed = own_speed;
  s.residual = residual;
  s.residual_steer = residual_steer;
  switch (algo) {
    case Algo::GailTrpo:
    case Algo::GailPpo: s.stage = 1; break;
    case Algo::GailPpoPadding: s.stage = 2; break;
    case Algo::MemoryGail:
      s.stage = 2;
      s.recurrent = true;
      break;
    case Algo::CrowdGail:
      s.stage = 3;
      s.recurrent = true;
      break;
    case Algo::Bc:
      s.stage = 2;
      s.recurrent = true;
      break;
  }
  return s;
}

namespace {

/// CrowdGAIL trained by GAIL (without_teacher's setting). Each value was chosen by a
/// measured run: docs/learning.md, "CrowdGAIL: comfort against ADE" (the comfort term, 1.2M
/// steps, 10 fresh scene episodes per rollout pass, the annealed lr, 4 discriminator passes
/// per iteration) and "CrowdGAIL without contacts" (issue 11): a learned agent's training
/// episode ends at its first contact with value 0, so touching someone costs the whole
/// remaining return (about 1 / (1 - gamma) rewards); and it sees its neighbours' velocities,
/// so it can tell one closing in from one walking beside it.
void crowdgail_by_gail(TrainConfig& c) {
  c.comfort_coef = 0.3;
  c.collision_penalty = 1.0;
  c.total_steps = 1200000;
  c.scene_episodes = 10;
  c.lr_anneal = true;
  c.disc_updates = 4;
  c.collision_terminal = true;
  c.neighbour_velocity = true;
}

/// The DAgger teacher's recipe on top of crowdgail_by_gail (issue 11, docs/learning.md
/// "CrowdGAIL's default: BC, then DAgger from ORCA"), used where ORCA's generators populate the
/// scene: the times to contact in the observation; BC, then 20 DAgger rounds, each rolling the
/// policy out jointly from the demonstrations' starts and 160 fresh scene episodes, acting as
/// it is evaluated (the mean of 3 samples per step), labelling every decision with ORCA at the
/// scene's radius_margin + 0.075 m and refitting by 5 BC passes over the aggregate; the model
/// is the round that does best on 40 held-out expert episodes (DAgger's return step; no
/// contact, then the lowest ADE), its fitted sigma halved (dagger_noise_scale, chosen on those
/// validation trajectories at seeds 1-3). No adversarial step: measured, GAIL after it moved
/// the ADE by -0.03 to +0.05 m and brought a contact back at one seed of three. gamma and the
/// ttc / same-direction terms are session 9's GAIL setting, for a run that sets total_steps > 0.
/// without_teacher undoes exactly the keys this sets.
void with_teacher(TrainConfig& c) {
  c.total_steps = 0;
  c.scene_episodes = 160;
  c.neighbour_ttc = true;
  c.dagger_rounds = 20;
  c.dagger_margin = 0.075;
  c.dagger_epochs = 5;
  c.dagger_samples = 3;
  c.dagger_noise_scale = 0.5;
  c.dagger_validation = 40;
  c.gamma = 0.97;
  c.ttc_coef = 1.0;
  c.ttc_horizon = 1.0;
  c.same_direction_coef = 2.0;
}

}  // namespace

TrainConfig default_config(Algo algo) {
  TrainConfig c;
  c.algo = algo;
  switch (algo) {
    case Algo::CrowdGail:
      crowdgail_by_gail(c);
      with_teacher(c);  // default_config(algo, scene) drops it where the people are recorded
      break;
    case Algo::Bc:
      c.bc_epochs = 200;
      c.total_steps = 0;
      break;
    default: break;
  }
  return c;
}

void without_teacher(TrainConfig& c) {
  if (c.algo != Algo::CrowdGail) return;
  // Every key with_teacher changes goes back to its value in CrowdGAIL by GAIL; the others
  // stay as they are. Keys are compared and copied as config.toml writes and reads them.
  TrainConfig plain;
  plain.algo = c.algo;
  crowdgail_by_gail(plain);
  TrainConfig taught = plain;
  with_teacher(taught);
  const std::vector<Field> from = fields(plain), changed = fields(taught), to = fields(c);
  for (size_t i = 0; i < to.size(); ++i) {
    const std::string value = from[i].print();
    if (changed[i].print() == value) continue;
    const toml::table t = toml::parse("v = " + value);
    to[i].read(*t.get("v"), {"without_teacher", 0, 0});
  }
}

TrainConfig default_config(Algo algo, const Scene& scene) {
  TrainConfig c = default_config(algo);
  if (!scene.generators.empty()) return c;
  // No generators: the scene's people come from a recording (scenes/eth_ucy_open.toml), and
  // each is learned alone among the real others (the trainer's RolloutPlan); docs/learning.md,
  // "Learning from real people", measures each value.
  without_teacher(c);    // recorded people cannot be asked what they would do
  c.scene_episodes = 0;  // nothing to draw fresh episodes from
  // A split's train files hold ~100k demo samples (zara1: 1669 people), 100x circle
  // crossing's. BC alone: 50 epochs. The GAIL variants: a 10-epoch warm start and 200k
  // steps (~7,000 pedestrians walked among the real others). The 50-epoch warm start was
  // 70 % of a 100k-step run's time, and with 20k GAIL steps the walker, once pushed back by
  // a replayed body, kept walking away from its goal (26 of eth's 251 val pedestrians;
  // 15 with these values, val ADE 1.166 -> 1.090 m): docs/learning.md, "Learning from
  // real people".
  c.bc_epochs = c.algo == Algo::Bc ? 50 : 10;
  if (c.algo != Algo::Bc) c.total_steps = 200000;
  return c;
}

void apply_config_text(const std::string& text, const std::string& path, TrainConfig& cfg) {
  toml::table root;
  try {
    root = toml::parse(std::string_view(text), std::string_view(path));
  } catch (const toml::parse_error& e) {
    throw InputError(pos_of(path, e.source()), std::string(e.description()));
  }
  TrainConfig work = cfg;
  const std::vector<Field> all = fields(work);
  std::vector<std::string> sections;
  for (const Field& f : all)
    if (std::find(sections.begin(), sections.end(), f.section) == sections.end()) sections.push_back(f.section);
  for (auto&& [skey, snode] : root) {
    const std::string sname(skey.str());
    if (std::find(sections.begin(), sections.end(), sname) == sections.end()) {
      throw InputError(pos_of(path, skey.source()), "unknown section [" + sname + "]; did you mean [" +
                                                        std::string(closest(sname, sections)) + "]?");
    }
    const toml::table* t = snode.as_table();
    if (!t) throw InputError(pos_of(path, snode.source()), "[" + sname + "] must be a table");
    std::vector<std::string> keys;
    for (const Field& f : all)
      if (f.section == sname) keys.push_back(f.key);
    for (auto&& [k, v] : *t) {
      const std::string kname(k.str());
      auto it =
          std::find_if(all.begin(), all.end(), [&](const Field& f) { return f.section == sname && f.key == kname; });
      if (it == all.end()) {
        std::string allowed;
        for (const auto& key : keys) allowed += (allowed.empty() ? "" : ", ") + key;
        throw InputError(pos_of(path, k.source()), "unknown key '" + kname + "' in [" + sname + "]; did you mean '" +
                                                       std::string(closest(kname, keys)) +
                                                       "'? allowed keys: " + allowed);
      }
      it->read(v, pos_of(path, v.source()));
    }
  }
  if (const auto c = first_conflict(work)) {
    const toml::node* n = nullptr;
    for (const char* key : c->keys)
      if (!n) n = root.at_path(key).node();
    validate(work, n ? pos_of(path, n->source()) : SourcePos{path, 0, 0});
  }
  if (work.minibatch > work.steps_per_iter)
    work.minibatch = work.steps_per_iter;  // a minibatch cannot exceed the batch
  cfg = work;
}

void apply_config_file(const std::string& path, TrainConfig& cfg) { apply_config_text(read_file(path), path, cfg); }

std::string to_toml(const TrainConfig& cfg) {
  TrainConfig copy = cfg;
  std::ostringstream out;
  out << "# crowdgail training configuration (resolved)\n";
  std::string section;
  for (const Field& f : fields(copy)) {
    if (!f.written()) continue;
    if (f.section != section) {
      section = f.section;
      out << "\n[" << section << "]\n";
    }
    out << f.key << " = " << f.print() << "\n";
  }
  return out.str();
}

}  // namespace cg::learn
