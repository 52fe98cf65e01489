#pragma once
// ETH/UCY pedestrian data in Social-GAN's text format (assets/eth_ucy/SOURCE.md):
// one observation per line, `frame_id ped_id x y` separated by tabs or spaces, x and y in
// metres, 2.5 annotated frames per second (frame ids step by 10 = 0.4 s).
// Three uses: the importer to our trajectory format, two windowings of the test split for
// trajectory prediction (obs 8 + pred 12 steps) -- Social-GAN's frame windows and Schöller
// et al.'s per-track windows -- and the constant-velocity predictors evaluated on them.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sim/trajectory.h"
#include "sim/vec2.h"

namespace cg {

/// One line of an ETH/UCY file.
struct EthUcyRow {
  double frame = 0.0;  ///< frame id (video frame; annotated every 10).
  double ped = 0.0;    ///< pedestrian id (printed as a float in the files).
  Vec2 position;       ///< m
  int line = 0;        ///< 1-based line in the file, for messages.
};

struct EthUcyFile {
  std::string path;
  std::vector<EthUcyRow> rows;  ///< in file order.
};

/// Parses one file; throws InputError "FILE:LINE:COLUMN: ..." on a malformed line,
/// a non-finite number or a duplicate (frame, pedestrian) pair. Blank lines are skipped.
EthUcyFile parse_eth_ucy(std::string_view text, const std::string& path);
EthUcyFile read_eth_ucy(const std::string& path);
/// The .txt files of `path`: the file itself, or a folder's *.txt sorted by name
/// (not recursive). Throws InputError when there are none.
std::vector<std::string> eth_ucy_files(const std::string& path);

/// s per frame id: 0.4 s between annotations 10 frame ids apart.
inline constexpr double kEthUcySecondsPerFrame = 0.04;
/// Frame ids between consecutive annotations.
inline constexpr double kEthUcyFrameStep = 10.0;

struct ImportOptions {
  double radius = 0.3;  ///< m, given to every pedestrian.
  /// s: 0 = one episode per file; > 0 cuts each file into windows [k W, (k+1) W) of
  /// its time axis (t = frame * 0.04 s), one episode each, tracks cut at the boundaries.
  double window = 0.0;
  /// Pieces of track with fewer points than this are dropped (a single point has no motion).
  int min_points = 2;
};

/// One imported episode: where it came from.
struct ImportedEpisode {
  int episode = 0;
  std::string file;
  double first_frame = 0.0, last_frame = 0.0;  ///< frame ids spanned by the window.
  int agents = 0;
};

struct ImportResult {
  TrajectorySet set;
  std::vector<ImportedEpisode> episodes;
};

/// Turns files into trajectories: episode ids count from `first_episode` over files (in
/// the given order) and windows; in each episode agents are numbered 0.. by ascending
/// pedestrian id; step = (frame - episode's first frame) / 10, t = step * 0.4 s (so an
/// agent that enters late starts at a step > 0); goal = the piece's last position;
/// velocities by finite differences: v_k = (p_k - p_{k-1}) / 0.4 s for k >= 1 and
/// v_0 = (p_1 - p_0) / 0.4 s (the first observed velocity, as pedestrians are already
/// walking when annotation starts). Throws InputError at the offending line when a track
/// skips annotations (frame ids not 10 apart).
ImportResult import_eth_ucy(const std::vector<EthUcyFile>& files, const ImportOptions& options, int first_episode = 0);

// ---- Social-GAN protocol (sgan/data/trajectories.py, TrajectoryDataset) ----

struct SganOptions {
  int obs_len = 8;    ///< observed steps (3.2 s)
  int pred_len = 12;  ///< predicted steps (4.8 s)
  int skip = 1;       ///< windows start every `skip` distinct frames.
  int min_ped = 1;    ///< keep a window only with MORE than min_ped full tracks.
};

/// One pedestrian fully present in a window.
struct SganTrack {
  double ped = 0.0;
  std::vector<Vec2> positions;  ///< m, one per window frame: obs_len + pred_len (sgan), fewer at a track's end (track).
};

/// A window of one file: Social-GAN's (every pedestrian fully present in obs_len + pred_len
/// consecutive frames) or, from track_windows, one piece of one pedestrian's track.
struct SganWindow {
  std::string file;
  int start = 0;                  ///< index of the window's first frame among the file's distinct frames.
  std::vector<double> frames;     ///< the window's frame ids (obs_len + pred_len, or a track window's).
  std::vector<SganTrack> tracks;  ///< by ascending pedestrian id.
  /// Filled by add_present_pedestrians (empty otherwise): every pedestrian of the file with a
  /// row at the window's frame `present_from`, by ascending id, positions (m) from that frame
  /// on through the window's frames while its track lasts (positions[0] at frames[present_from]).
  std::vector<SganTrack> present;
  int present_from = -1;
};

/// Fills each window's `present` with the file's pedestrians at frame frames[at] (at < the
/// window's frame count), the scored ones included: the company a goal-conditioned
/// prediction replays (learning/prediction.h). `windows` must come from `file`.
void add_present_pedestrians(const EthUcyFile& file, std::vector<SganWindow>& windows, int at);

/// Social-GAN's windows of one file: the sorted distinct frame ids, a window of
/// obs_len + pred_len consecutive ones starting at every `skip`-th, the pedestrians with
/// a row in every frame of the window, kept when more than min_ped such pedestrians.
/// (Social GAN checks only that a track's first and last rows fall on the window's ends;
/// that is the same rule on files whose tracks have no gaps, as all of ETH/UCY's.)
std::vector<SganWindow> sgan_windows(const EthUcyFile& file, const SganOptions& options = {});

// ---- Schöller et al.'s per-track windows (cschoeller/constant_velocity_pedestrian_motion,
//      ped_dataset.py PedDataset and dataset_utils.py Sample.slice) ----

/// The two versions of their Sample.slice (docs/evaluation.md, "Schöller et al.'s per-track windows").
enum class TrackSlicing {
  /// Commit 6592976, after the "data loading fix" their README's 0.39/0.83 and 0.28/0.56 come
  /// from: every track of at least min_length points slides; windows with at least min_length
  /// points are kept (L - min_length + 1 windows of a track of L points).
  Fixed,
  /// The first commit (27bad15): a track of min_length .. obs_len + pred_len points is one window
  /// (itself); a longer track slides and keeps windows with MORE than min_length points
  /// (L - min_length windows).
  Initial,
};

struct TrackWindowOptions {
  int obs_len = 8;      ///< observed steps (3.2 s)
  int pred_len = 12;    ///< predicted steps at most (4.8 s); a window holds at most obs_len + pred_len points
  int min_length = 10;  ///< points: a track with fewer gives nothing; see TrackSlicing for windows
  TrackSlicing slicing = TrackSlicing::Fixed;
};

/// Schöller et al.'s windows of one file, one pedestrian each, by ascending pedestrian id and
/// then start: the windows positions[i : i + obs_len + pred_len] (clipped at the track's end)
/// of each track (contiguous, 0.4 s apart; a gap is an InputError at its line) for
/// i = 0, 1, ..., kept by `options.slicing`'s rule. Windows near a track's end are shorter, so
/// their future is shorter than pred_len (prediction_errors scores only the steps that exist).
/// `start` is the index of the window's first frame among the file's distinct frames; windows
/// ignore who else is present. Needs obs_len < min_length <= obs_len + pred_len.
std::vector<SganWindow> track_windows(const EthUcyFile& file, const TrackWindowOptions& options = {});

/// Constant-velocity prediction (Schöller et al. 2020, "OUR"): the last observed
/// displacement d = x_{obs-1} - x_{obs-2} per step, rotated by `angle` (rad, counter-
/// clockwise; 0 for the deterministic model), repeated: x_{obs-1+k} = x_{obs-1} + k R d.
/// Returns pred_len positions (m).
std::vector<Vec2> constant_velocity_prediction(const SganTrack& track, int obs_len, int pred_len, double angle = 0.0);

/// m/s: mean speed over the observed points, (sum_{k=1}^{obs_len-1} |x_k - x_{k-1}|) / ((obs_len - 1) 0.4 s).
double observed_speed(const SganTrack& track, int obs_len);

/// Speeds (m/s) a goal-conditioned predictor walks at: the observed speed clamped to [min, max]
/// (a standing pedestrian still reaches a nearby endpoint; annotation jitter is not a sprint).
struct PredictionSpeed {
  double min = 0.2;  ///< m/s
  double max = 3.5;  ///< m/s (ETH's annotated speeds reach 3.3 m/s, its 99th percentile)
  double of(const SganTrack& track, int obs_len) const;
};

/// The true endpoint: the track's position at its last valid future step,
/// x_{obs_len + T - 1} with T = future_steps(track, obs_len, pred_len). Privileged information.
Vec2 true_endpoint(const SganTrack& track, int obs_len, int pred_len);

/// Straight line to the true endpoint g (the reference of an oracle-goal predictor): from
/// x = x_{obs_len-1} at `speed` (m/s) along (g - x)/|g - x|, stopping at g:
/// pred_k = x + min(k v 0.4 s, |g - x|) (g - x)/|g - x|, k = 1..pred_len. Returns pred_len positions (m).
std::vector<Vec2> straight_line_prediction(const SganTrack& track, int obs_len, int pred_len, double speed);

/// Future steps of a track that can be scored (the mask's length): min(pred_len, points - obs_len).
/// pred_len for Social-GAN's windows; fewer at the end of a track in Schöller's.
int future_steps(const SganTrack& track, int obs_len, int pred_len);

/// ADE and FDE (m) of one prediction (pred_len positions) against the track's future, masked to
/// its T = future_steps(track, obs_len, pred_len) valid steps (Schöller's metrics.py):
/// ADE = (1/T) sum_{k<T} |pred_k - x_{obs_len+k}|, FDE = |pred_{T-1} - x_{obs_len+T-1}|.
/// Throws std::invalid_argument when T < 1 (a track with no future).
struct DisplacementErrors {
  double ade = 0.0, fde = 0.0;
};
DisplacementErrors prediction_errors(const std::vector<Vec2>& prediction, const SganTrack& track, int obs_len,
                                     int pred_len);

/// Errors of a predictor on one test scene (all its windows pooled).
struct SganSceneResult {
  std::string scene;
  int windows = 0;
  int trajectories = 0;
  double ade = 0.0;  ///< m, mean over trajectories of the per-trajectory ADE (NaN if none).
  double fde = 0.0;  ///< m, mean over trajectories of the chosen sample's FDE.
  /// m: best-of-K with ADE and FDE minimised independently per trajectory (Schöller's
  /// evaluate.py); equals fde when samples == 1 or best == BestOfK::Independent.
  double fde_independent_min = 0.0;
};

/// How best-of-K picks a trajectory's errors among its K samples (both use the ground truth).
enum class BestOfK {
  MinAde,       ///< the sample of minimum ADE; FDE is that same sample's.
  Independent,  ///< min ADE and min FDE each over the K samples, possibly two different samples
                ///< (Schöller et al.'s evaluate.py: `min(sample_avg_disp)`, `min(sample_final_disp)`).
};

/// Pools per-trajectory errors into a scene result: samples[i] holds trajectory i's K >= 1
/// samples' errors; ADE = mean of each trajectory's min ADE, FDE by `best` (see BestOfK).
SganSceneResult pool_sample_errors(const std::vector<std::vector<DisplacementErrors>>& samples, BestOfK best,
                                   int windows, const std::string& scene_name);

/// The straight line to the true endpoint on windows, each trajectory at PredictionSpeed::of.
SganSceneResult evaluate_straight_line(const std::vector<SganWindow>& windows, const SganOptions& sgan,
                                       const PredictionSpeed& speed, const std::string& scene_name);

struct CvmOptions {
  int samples = 1;              ///< 1: deterministic CVM; K > 1: best of K noisy samples (CVM-S).
  double angle_std_deg = 25.0;  ///< degrees: std of the Gaussian heading noise of CVM-S.
  std::uint64_t seed = 0;
  BestOfK best = BestOfK::MinAde;  ///< which FDE `fde` reports when samples > 1.
};

/// Runs the constant-velocity model on windows (either rule's; errors masked to each track's
/// future_steps). With samples K > 1 each trajectory draws K headings
/// theta ~ N(0, angle_std^2) and keeps the best by `cvm.best`: an optimistic "oracle" rule, as
/// every best-of-K number is.
SganSceneResult evaluate_cvm(const std::vector<SganWindow>& windows, const SganOptions& sgan, const CvmOptions& cvm,
                             const std::string& scene_name);

}  // namespace cg
