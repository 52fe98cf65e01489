#pragma once
// Training configuration: the variants of the paper (Table 1) and every hyper-parameter,
// with documented defaults (docs/learning.md says where each comes from). A TOML file
// (`--config CFG.toml`) overrides any of them; the resolved config is written next to the
// model so a run can be traced and resumed.
#include <cstdint>
#include <string>
#include <vector>

#include "learning/nn/models.h"
#include "learning/observation.h"
#include "sim/scene.h"
#include "sim/util/errors.h"

namespace cg::learn {

enum class Algo { GailTrpo, GailPpo, GailPpoPadding, MemoryGail, CrowdGail, Bc };
/// "gail-trpo", "gail-ppo", "gail-ppo-padding", "memorygail", "crowdgail", "bc".
const char* to_string(Algo a);
/// Parses a name above; throws std::invalid_argument listing the allowed names.
Algo parse_algo(const std::string& name);
const std::vector<std::string>& algo_names();

/// How the discriminator's D = P(expert | s, a) becomes the policy's reward.
enum class RewardKind {
  NegLog1mD,  ///< -log(1 - D): always positive (the GAIL paper's form, survival bias).
  LogD,       ///< log D: always negative (rewards ending early).
  Logit,      ///< log D - log(1 - D) (AIRL/DAC-style, unbiased in sign).
};

struct TrainConfig {
  Algo algo = Algo::MemoryGail;
  std::uint64_t seed = 1;
  long total_steps = 300000;  ///< env (agent-)steps to collect in all.
  int steps_per_iter = 2048;  ///< agent-steps collected per iteration (at least).
  int threads = 1;            ///< rollout threads; results do not depend on it.
  int checkpoint_every = 10;  ///< iterations between checkpoints.
  /// Samples per gradient chunk of every minibatch update (BC, discriminator, PPO, value
  /// fit): the chunks' gradients are added in chunk order and shared over threads and MPI
  /// ranks, so results depend on this, never on the thread or rank count
  /// (learning/gail/data_parallel.h). 0: each minibatch's gradient in one piece, on one
  /// thread of every rank (the shipped models). TRPO's step is never chunked.
  int grad_chunk = 0;

  // Observation (learning/observation.h); stage and recurrence follow from `algo`.
  int window = 5;                   ///< n of the paper's xi[t-5:t].
  int neighbours = 4;               ///< K, CrowdGAIL only.
  bool goal_relative = true;        ///< our variant; false = the paper's absolute <t, x, y, xg, yg>.
  bool time = true;                 ///< keep t in the tuples (false: 0 in its place).
  bool goal_frame = true;           ///< agent-centric frame, x toward the goal (needs goal_relative;
                                    ///< docs/learning.md, "Observations", measures it).
  bool neighbour_velocity = false;  ///< CrowdGAIL also sees the neighbours' velocities (crowdgail: true).
  /// CrowdGAIL also sees each neighbour's velocity relative to its own and 1 / (1 + t), t its
  /// time to contact (ObsSpec::neighbour_ttc). Off by default.
  bool neighbour_ttc = false;
  /// The learned agent's top speed in units of its preferred speed (ObsSpec::speed_headroom):
  /// 1 = the unit disc of v_pref; recorded people (default_config with a scene without
  /// generators) get room to walk faster than their observed speed.
  double speed_headroom = 1.0;
  /// The observation also holds the agent's own v_pref in m/s (ObsSpec::own_speed).
  bool own_speed = false;
  /// The policy outputs a correction to the straight line at v_pref (ObsSpec::residual):
  /// a fresh network walks as the straight-line baseline does. Off by default.
  bool residual = false;
  /// With residual: the correction only steers (ObsSpec::residual_steer). Off by default.
  bool residual_steer = false;

  // Networks.
  std::vector<int> policy_hidden{64, 64};
  int lstm_hidden = 64;  ///< MemoryGAIL / CrowdGAIL policy LSTM.
  std::vector<int> disc_hidden{100, 100};
  int disc_lstm_hidden = 0;    ///< 0: the discriminator sees the flattened window.
  double init_log_std = -1.0;  ///< initial log sigma of the action noise.

  // PPO (Schulman et al. 2017; Stable-Baselines3 / OpenAI baselines defaults).
  double gamma = 0.99, gae_lambda = 0.95, clip = 0.2;  ///< gamma < 1: DAC's absorbing value is r / (1 - gamma).
  /// The recurrent critic: its own LSTM (sb3-contrib RecurrentPPO's default) or the actor's
  /// h with the gradient stopped. Either way the value loss leaves the actor's LSTM alone.
  /// Measured in docs/learning.md ("The critic never trains the actor's LSTM").
  nn::CriticInput critic = nn::CriticInput::OwnLstm;
  /// Value targets as (R - mean) / std of the returns so far (the value head's scale).
  /// Off by default, as measured in docs/learning.md ("The critic never trains the actor's LSTM").
  bool normalize_returns = false;
  /// Passes of value-only regression on the first iteration's returns before its first
  /// policy update, so PPO starts from a fitted critic rather than a cold one. 0 = off.
  /// Off by default, as measured in docs/learning.md ("The critic never trains the actor's LSTM").
  int value_warmup_epochs = 0;
  double lr = 1e-4;  ///< Adam step of the policy (PPO; TRPO's value fit); docs/learning.md, "Defaults".
  /// false: constant lr; true: lr * (1 - env_steps / total_steps) at each iteration (the
  /// linear anneal of OpenAI baselines' and Stable-Baselines3's PPO configurations).
  bool lr_anneal = false;
  int epochs = 10, minibatch = 256;
  double entropy_coef = 0.0, value_coef = 0.5, max_grad_norm = 0.5;
  /// Mirror-symmetry loss weight (Yu et al. 2018) in PPO and BC: the policy's left and right
  /// are learned as one, so no side-passing convention arises in self-play. 0 = off.
  double mirror_coef = 0.0;

  // TRPO (Schulman et al. 2015; OpenAI baselines trpo_mpi defaults).
  double max_kl = 0.01, cg_damping = 0.1, accept_kl_ratio = 1.5;
  int cg_iters = 10, line_search_steps = 10, value_epochs = 5;

  // Discriminator (Eq. 4.1; Ho & Ermon 2016, gradient penalty of Gulrajani et al. 2017).
  double disc_lr = 3e-4, gp_lambda = 1.0;
  int disc_updates = 2;  ///< passes over each iteration's policy samples.
  int disc_batch = 128;  ///< policy samples (and as many expert ones) per step.
  RewardKind reward = RewardKind::NegLog1mD;
  bool absorbing = true;  ///< DAC absorbing state at goal (see docs/learning.md).
  /// false: the discriminator's input leaves out the neighbour columns of stage 3, so it
  /// judges the agent's own motion only (the policy still sees them). Default true.
  bool disc_neighbours = true;

  // Episodes.
  bool collision_terminal = false;  ///< end a learned agent's episode at its first collision (crowdgail: true).
  /// With collision_terminal: a contact ends the return (GAE's value 0 after it) but not the
  /// walk, so the policy also learns from the steps in contact that follow (each charged
  /// collision_penalty and cut in turn). Off by default.
  bool collision_continues = false;
  double collision_penalty = 0.0;   ///< subtracted from the reward at a collision step.
  double comfort_coef = 0.0;        ///< CrowdGAIL: reward -= coef * (c - d) / c per violation.
  double comfort_distance = -1.0;   ///< m: c of that term; negative = each agent's own (the scene's).
  /// reward -= ttc_coef * (1 - t / ttc_horizon) per agent whose time to contact t (at the
  /// current velocities, learn::time_to_contact) is below ttc_horizon (s): a cost on
  /// closing in, before any comfort violation or contact. 0 = off.
  double ttc_coef = 0.0;
  double ttc_horizon = 1.0;
  /// k: the comfort and ttc terms of a pair are weighted 1 + k max(0, cos θ), θ the angle
  /// between the two agents' velocities (learn::same_direction_weight). 0 = off.
  double same_direction_coef = 0.0;
  /// Joint variants: episodes drawn fresh from the scene's generators for every rollout pass,
  /// besides the demonstrations' starts (the discriminator still sees only the demos). Their
  /// seeds have bit 63 set, so they never coincide with an `expert --seed` set. 0 = off.
  int scene_episodes = 0;

  // Demonstrations.
  /// Add every demo sample's left-right mirror (SequentialDemoBuffer::add_mirrored); needs
  /// goal_frame (docs/learning.md, "The Sequential DemoBuffer", measures it).
  bool mirror_demos = true;

  // Behaviour cloning (the `bc` algorithm, and a warm start for every GAIL variant).
  int bc_epochs = 200;  ///< passes over the demo buffer before GAIL (bc: the whole run).
  double bc_lr = 1e-3;
  /// Weight of the BC term -log π(a_E|o_E) on a demo minibatch added to every PPO minibatch
  /// (the policy mean only; the log-std stays PPO's). 0 = off.
  double bc_coef = 0.0;
  /// Weight of a BC term on the iteration's own rollout samples, each labelled with the action
  /// ORCA (the scene's [orca]) would take in that state (DAgger's relabelling, Ross, Gordon &
  /// Bagnell 2011), added to every PPO minibatch like bc_coef's (the policy mean only). Not
  /// GAIL: it queries the expert during training; the labels are ORCA's whatever the scene's own
  /// expert is. 0 = off.
  double dagger_coef = 0.0;
  /// m: the labelling ORCA's radius_margin is the scene's plus this (a teacher that passes
  /// wider than the recorded expert). 0 = the scene's ORCA.
  double dagger_margin = 0.0;
  /// Rounds of the DAgger warm start (Ross, Gordon & Bagnell 2011) after the BC warm start:
  /// each rolls the current policy out jointly (acting as dagger_samples says) on the
  /// demonstrations' episodes and cfg.scene_episodes generated ones, labels every decision
  /// with ORCA's action (radius_margin + dagger_margin, as dagger_coef's labels), adds
  /// these pairs (and, with mirror_demos, their mirrors) to an aggregate beside the demo
  /// buffer, and refits the policy by BC on the whole aggregate (dagger_epochs passes).
  /// It queries the expert in the policy's own states: not imitation from demonstrations
  /// alone. CrowdGAIL only (ORCA's reciprocity holds when every agent is learned). 0 = off
  /// (the struct's value; default_config(CrowdGail) sets 20, with dagger_margin 0.075,
  /// dagger_epochs 5, dagger_samples 3, dagger_noise_scale 0.5, dagger_validation 40).
  int dagger_rounds = 0;
  /// BC passes over the aggregate after each DAgger round.
  int dagger_epochs = 20;
  /// How a DAgger round's rollouts act: 0, the mean action; K > 0, the mean of K samples
  /// of the policy's Gaussian per step, as `crowdgail eval --rollouts K` and reproduce's
  /// evaluation act, so the rounds visit (and the teacher labels) the states a sampled
  /// policy reaches.
  int dagger_samples = 0;
  /// The model's action noise after the last DAgger round: the log-std BC fitted plus
  /// ln(dagger_noise_scale), so σ = the fitted σ × this (0 < s ≤ 1; 1 keeps it). The teacher
  /// is deterministic: the fitted σ (about 0.09 v_pref) measures the student's systematic fit
  /// error, correlated from step to step, not noise in the labels, so sampling it anew each step
  /// adds a noise no teacher decision has. The rounds themselves act with the fitted σ
  /// (dagger_samples), and dagger/round_K/ keeps it. Used only when DAgger rounds ran and no GAIL
  /// step follows (total_steps = 0; GAIL restarts its noise at init_log_std).
  double dagger_noise_scale = 1.0;
  /// DAgger's return step (Ross, Gordon & Bagnell 2011, Algorithm 3.1: the best policy on
  /// validation). N > 0: after each round its policy, with dagger_noise_scale applied and
  /// acting as dagger_samples says (sample seed 0), walks jointly from the starts of N
  /// held-out episodes of the scene's expert (seeds dagger_validation_seed .. + N - 1, as
  /// `crowdgail expert --episodes N --seed S` writes them), and the model is the round whose
  /// walks touched anyone least often, then the lowest ADE, then the later round (with
  /// total_steps > 0, GAIL starts from that round). 0 = the last round. The seeds may not be
  /// episode ids of the demonstrations.
  int dagger_validation = 0;
  int dagger_validation_seed = 200;

  /// The observation layout this algorithm uses.
  ObsSpec obs_spec() const;
  bool uses_trpo() const { return algo == Algo::GailTrpo; }
  bool recurrent() const { return obs_spec().recurrent; }
  bool joint() const { return algo == Algo::CrowdGail; }
};

/// Defaults for `algo` (the variant's default configuration).
TrainConfig default_config(Algo algo);
/// CrowdGAIL (`c.algo`; other algorithms are left as they are) without its DAgger teacher:
/// GAIL alone, 1,200,000 steps with 10 fresh scene episodes per rollout pass, the observation
/// and reward it had before the DAgger default (issue 11, docs/learning.md). Every key the
/// teacher's recipe (config.cpp's with_teacher) sets goes back to CrowdGAIL-by-GAIL's value,
/// found by comparing the two configurations key by key; the rest of `c` is kept.
/// default_config's starting point on recorded people.
void without_teacher(TrainConfig& c);
/// The defaults for `algo` adapted to `scene`: the same as default_config(algo) for a scene
/// with generators; a scene without them (its people come from a recording, e.g.
/// scenes/eth_ucy_open.toml at 0.4 s) gets the values measured on real people.
TrainConfig default_config(Algo algo, const Scene& scene);
/// The checks across fields, in one place for apply_config_text and learn::train():
/// [obs] goal_frame needs goal_relative; [demos] mirror needs goal_frame; [episode]
/// scene_episodes > 0 needs a joint algorithm (crowdgail). Throws InputError at `where`
/// (apply_config_text gives the TOML key's FILE:LINE:COLUMN instead).
void validate(const TrainConfig& cfg, const SourcePos& where);
/// Applies the keys of a TOML file over `cfg`; throws InputError (FILE:LINE:COLUMN) on an
/// unknown key (naming the closest), a wrong type, an out-of-range value or a combination
/// validate() rejects (at the key that sets it).
void apply_config_file(const std::string& path, TrainConfig& cfg);
/// The same from text (`path` names it in messages).
void apply_config_text(const std::string& text, const std::string& path, TrainConfig& cfg);
/// The resolved configuration as TOML that apply_config_text reads back identically.
std::string to_toml(const TrainConfig& cfg);

}  // namespace cg::learn
