#pragma once
// The DAgger warm start (Ross, Gordon & Bagnell 2011, Algorithm 3.1), run after the BC
// warm start when [bc] dagger_rounds > 0: each round rolls the current policy out, labels
// every decision with a teacher's action (ORCA, the scene's [orca] with radius_margin +
// dagger_margin), adds the pairs to an aggregate that starts as the demo buffer, and refits
// the policy by behaviour cloning on the whole aggregate. The teacher is queried in the
// policy's own states, which demonstrations alone (GAIL's setting, recorded people) do not
// allow; docs/learning.md, "A DAgger warm start", measures it.
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "learning/config.h"
#include "learning/gail/collect.h"
#include "learning/nn/optim.h"
#include "learning/policy.h"
#include "learning/rollout.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg::learn {

/// Observations with their labels: the demo buffer's samples, then every round's. Kept
/// normalised, one block per addition (the demonstrations', then each round's with its
/// mirror images), because the normaliser stays at the demonstrations' statistics through the
/// rounds: a round appends a block without copying the others, the refit needs no second,
/// normalised copy of the whole set, and the fit's mean actions are computed a block at a time
/// (over the whole set at once, 1.4M columns at 160 scene episodes per round, the network's
/// intermediates took most of a 13 GB high-water mark). Column j of the set is column j -
/// start of the block holding it.
struct LabelledSet {
  std::vector<Eigen::MatrixXf> obs;  ///< blocks, dim x n_b: normalised observations.
  std::vector<Eigen::MatrixXf>
      mirror;                        ///< their normalised mirrors (normalised_mirror); empty without the mirror loss.
  std::vector<Eigen::Index> starts;  ///< first column of each block.
  Eigen::MatrixXf act;               ///< 2 x N, labels in the policy's frame, units of v_pref.
  Eigen::Index demos = 0;            ///< the first `demos` columns (block 0) are the demonstrations'.
  Eigen::Index size() const { return act.cols(); }
  /// Appends a block of `obs.cols()` normalised columns (and their normalised mirrors when
  /// the set keeps them) with their labels; a block of no columns adds nothing.
  void append(Eigen::MatrixXf obs, Eigen::MatrixXf mirror, const Eigen::MatrixXf& labels);
  /// Columns idx[from .. from + count) of the set into o, a (and m when it keeps mirrors).
  void gather(const std::vector<Eigen::Index>& idx, size_t from, size_t count, Eigen::MatrixXf& o, Eigen::MatrixXf& a,
              Eigen::MatrixXf& m) const;
};

/// The set holding the demonstrations alone: `raw` (dim x N) normalised by `policy`, with
/// their mirrors when cfg.mirror_coef > 0, and their actions.
LabelledSet demo_set(const NavPolicy& policy, const TrainConfig& cfg, const Eigen::MatrixXf& raw,
                     const Eigen::MatrixXf& actions);

/// Appends `added` to `set`, and with `mirrored` also its left-right mirror
/// (mirror_observation, label (a_x, -a_y)), as SequentialDemoBuffer::add_mirrored does for
/// the demonstrations: one block, normalised by `policy` (and its normalised mirrors when
/// cfg.mirror_coef > 0). Returns the number of columns appended.
Eigen::Index aggregate(const NavPolicy& policy, const TrainConfig& cfg, const LabelledStates& added, bool mirrored,
                       LabelledSet& set);

/// DAgger's return step (Ross, Gordon & Bagnell 2011, Algorithm 3.1: the best policy on
/// validation, cfg.dagger_validation > 0): how one round's policy walks the validation episodes.
struct ValidationScore {
  int walks = 0;    ///< learned walks: the validation trajectories.
  int touched = 0;  ///< walks that touched anyone (a contact: the audit's collision).
  double ade = 0;   ///< m, mean over the walks.
};
/// True when `a` is a better round than `b`: fewer walks touched, then a lower ADE (a tie is
/// not better: the caller keeps the later of equal rounds by replacing on !better(b, a)).
bool better(const ValidationScore& a, const ValidationScore& b);

/// What one round did, for MODEL_DIR/dagger_log.csv.
struct DaggerRoundStats {
  int round = 0;                       ///< 1-based.
  Eigen::Index decisions = 0;          ///< labelled decisions of the round's rollouts.
  Eigen::Index aggregate = 0;          ///< samples in the aggregate after the round.
  int walks = 0, collided = 0, reached = 0;  ///< of the round's rollouts (before the refit).
  double label_mse = 0;   ///< mean |mean action - label|^2 over the round's decisions, before the refit.
  double nll = 0;         ///< BC negative log-likelihood of the last refit pass (the aggregate).
  /// Mean |mean action - label|^2 after the refit, over the demonstrations' samples and
  /// over the teacher's (every round's so far).
  double fit_mse_demos = 0, fit_mse_labels = 0;
  ValidationScore validation;  ///< cfg.dagger_validation > 0; walks = 0 otherwise.
};

/// The model a DAgger round ships as: `policy`'s log-std plus ln cfg.dagger_noise_scale (its
/// σ times the scale; the mean unchanged). Scale 1 leaves it as it is.
void apply_noise_scale(NavPolicy& policy, const TrainConfig& cfg);

/// Throws InputError naming `demos_path` when cfg.dagger_validation > 0 and one of the
/// validation seeds is an episode id of `demos` (validation must be held out).
void check_held_out(const TrainConfig& cfg, const TrajectorySet& demos, const std::string& demos_path);

/// The held-out episodes: cfg.dagger_validation runs of the scene's expert from seed
/// cfg.dagger_validation_seed on (what `crowdgail expert --episodes N --seed S` writes, the
/// same numbers), on cfg.threads threads in this process.
TrajectorySet validation_episodes(const Scene& scene, const TrainConfig& cfg);

/// `policy` as the model of its round would be (apply_noise_scale), every
/// agent learned at once from each validation trajectory's start, acting as the rounds act
/// (cfg.dagger_samples; sample seed 0), scored as `crowdgail eval --joint` scores. Local to
/// this process: under MPI every rank computes the same score.
ValidationScore validate_round(const Scene& scene, const TrajectorySet& validation, const NavPolicy& policy,
                               const TrainConfig& cfg);

/// Round `round` (1-based): collect_labelled_states with `policy` on `tasks`, aggregate
/// (mirrored when cfg.mirror_demos), then cfg.dagger_epochs bc_epoch passes with `adam`
/// over the whole aggregate (normalised by the policy's normaliser, which the rounds do not
/// update).
DaggerRoundStats dagger_round(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> tasks,
                              const TrainConfig& cfg, NavPolicy& policy, nn::Adam<float>& adam, LabelledSet& set,
                              int round, nn::Rng& rng);

}  // namespace cg::learn
