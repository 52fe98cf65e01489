#pragma once
// The protocol of `crowdgail reproduce` (docs/reproduce.md): which scene seeds demonstrate
// and test, how models are evaluated, the learned variants, the ETH/UCY stage's windows, and
// which methods each table and figure shows. Everything a reader compares with the paper is
// here; the stages only follow it.
#include <cstdint>
#include <string>
#include <vector>

namespace cg::reproduce {

inline constexpr int kTrainFirstSeed = 0;   ///< demonstrations to learn from: scene seeds 0..9.
inline constexpr int kTestFirstSeed = 100;  ///< test cases: scene seeds 100..109 (disjoint).
inline constexpr int kEpisodes = 10;        ///< the paper's 10 training and 10 test scenarios.
inline constexpr int kEvalRollouts = 3;     ///< the paper's 3 averaged stochastic rollouts.
inline constexpr std::uint64_t kEvalSeed = 0;
inline constexpr double kEthWindow = 20.0;  ///< s: one ETH/UCY episode per 20 s of recording.
inline constexpr double kEthRadius = 0.25;  ///< m: pedestrians walk closer than CrowdNav's 0.3 m discs.
inline constexpr int kEthWindowsQuick = 4, kEthWindowsFull = 12;
inline constexpr const char* kEthTestScene = "zara1";  ///< leave-one-out test recording evaluated.

/// The human-likeness stage (stage_human.cpp, docs/reproduce.md "Human-likeness"): the goal
/// protocol (docs/evaluation.md §6) on the held-out scenes of ETH/UCY's leave-one-scene-out
/// splits; --quick runs zara1 alone.
std::vector<std::string> human_scenes(bool quick);
inline constexpr double kHumanRadius = 0.3;          ///< m, every pedestrian's body (crowdgail's default).
/// Pedestrians per split a calibration fits and picks on (evenly spaced), x --budget-scale:
/// crowdgail calibrate's default in the full run, a third of it in --quick (its budget).
inline constexpr int kHumanCalibrationCases = 300, kHumanCalibrationCasesQuick = 100;
inline constexpr int kHumanTrackPedestrians = 4;     ///< pedestrians drawn per scene in the tracks figure.
/// Learned variants trained on each split's people (scene-adapted defaults, one training
/// seed: the run's first), and the rules with their default parameters.
extern const std::vector<std::string> kHumanAlgos;
extern const std::vector<std::string> kHumanRules;
/// Methods of the ADE chart and the tracks figure (table keys; kHumanChosenKey = the learned
/// variant with the lowest val ADE).
extern const std::vector<std::string> kHumanFigureKeys;
inline constexpr const char* kHumanChosenKey = "chosen_on_val";
/// s per scene, measured on zara1 with --quick --threads 2 on an idle 2-core machine (session 8,
/// docs/reproduce.md): both calibrations per 300 pedestrians per split (57.8 s for 100), the
/// four trainings at budget scale 1 with the recorded-people defaults (bc 36.4, gail-ppo 21.4,
/// memorygail 56.7, crowdgail 63.2), every evaluation (3 s). The stage prints their sum
/// (calibration x cases / 300, training x --budget-scale) as its expected wall time; a machine
/// shared with other jobs takes several times longer (load ~15: 22 min for the quick stage with
/// the previous defaults).
inline constexpr double kHumanCalibrateSeconds = 173, kHumanTrainSeconds = 178, kHumanEvalSeconds = 3;

/// A learned variant. Its training budget is its default configuration's total_steps
/// (learning/config.cpp default_config: 300,000 for the single-agent GAIL variants, 0 for
/// crowdgail, trained by BC and DAgger; docs/reproduce.md gives what they reach and how long
/// they take),
/// the same in --quick and the full run, times --budget-scale.
struct Variant {
  const char* algo;   ///< learn::parse_algo name, also the folder and table key.
  const char* label;  ///< the name in tables and figures.
  /// s: wall time of one circle-crossing training at budget scale 1 with `--threads 2` on 2
  /// idle cores (session 13's full run, docs/reproduce.md; crowdgail: session 15's quick run,
  /// its BC + DAgger default); the plan line's estimate.
  double expected_seconds;
};
/// Every variant, in the order they are trained, evaluated and listed.
const std::vector<Variant>& variants();
/// The variant named `algo`; nullptr when there is none.
const Variant* find_variant(const std::string& algo);

/// Social-GAN on circle crossing (stage_sgan.cpp, docs/reproduce.md): SGAN-20VP-20 (the
/// paper's model, with pooling) trained on the demonstrations' 8 + 12 step windows for the
/// authors' 200 epochs, evaluated open loop (the paper's protocol) and as a receding-horizon
/// policy; table keys and labels of the two.
inline constexpr const char* kSganAlgo = "sgan-p";
inline constexpr double kSganEpochs = 200;
inline constexpr const char* kSganOpenLoopKey = "social_gan_open_loop";
inline constexpr const char* kSganOpenLoopLabel = "Social-GAN (paper's protocol: 8 observed + 12 predicted)";
inline constexpr const char* kSganRecedingKey = "social_gan_receding";
inline constexpr const char* kSganRecedingLabel = "Social-GAN (receding horizon)";

/// Social-GAN on ETH/UCY (stage_sgan_eth.cpp, the full run only): both variants trained on
/// each of the five leave-one-scene-out splits as their authors did (docs/social_gan.md), at
/// the run's first training seed, scored on the split's test/ by the authors' rule, best of
/// kSganSamples.
inline constexpr int kSganSamples = 20;
inline constexpr std::uint64_t kSganEvalSeed = 0;  ///< crowdgail eval --protocol sgan's default
/// The published ADE / FDE (m) the table sits beside: Gupta et al. 2018, Table 1
/// (SGAN-20V-20, SGAN-20VP-20), and the authors' released SGAN-20V-20 checkpoints (their
/// model zoo), in the order the splits are trained.
struct SganReference {
  const char* scene;
  double v_ade, v_fde;      ///< SGAN-20V-20, published
  double vp_ade, vp_fde;    ///< SGAN-20VP-20, published
  double zoo_ade, zoo_fde;  ///< SGAN-20V-20, model zoo
};
extern const std::vector<SganReference> kSganReference;
/// Pedestrian-trajectories per second of wall time of one training (the D and G batches of an
/// iteration, validations included) with `--threads 2` on 2 idle cores: the median over the
/// five splits of session 13's full run (docs/reproduce.md, "Full run end to end"). At load
/// average 10-20 one thread gave 6,100 and 3,900 (session 10). The stage prints iterations x
/// trajectories per iteration / rate as each training's expected wall time.
inline constexpr double kSganTrajPerSecond = 20100, kSganPoolTrajPerSecond = 19400;
/// s: Social-GAN's training on the circle-crossing windows, one seed (session 13's full run).
inline constexpr double kSganCircleSeconds = 17;

/// The tables' name of a baseline ("Straight line" for straight_line, ...).
std::string label_of_baseline(const std::string& name);

// Which methods (evaluation keys) each table and figure shows, in order.
extern const std::vector<std::string> kTable1Keys;
extern const std::vector<std::string> kFigure3Keys;
extern const std::vector<std::string> kFigure4Keys;
extern const std::vector<std::string> kSocialKeys;
extern const std::vector<std::string> kSocialLabels;  ///< kSocialKeys relabelled for the social chart.
extern const std::vector<std::string> kSocialMetrics;
extern const std::vector<std::string> kEthKeys;
extern const std::vector<std::string> kEthMetrics;

/// Where the ETH/UCY dataset is looked for when --eth-ucy is not given, as the report and
/// the help name it. The one place that decides the default dataset location.
extern const char* const kDefaultEthUcyText;
/// The repository's assets/eth_ucy (relative to the current folder, then to the program's
/// folder), else empty.
std::string default_eth_ucy_dataset();
/// scenes/NAME in the repository (the current folder, or beside the program's); empty when absent.
std::string find_scene_file(const std::string& name);

}  // namespace cg::reproduce
