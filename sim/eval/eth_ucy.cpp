// ETH/UCY reader, importer to trajectory sets, Social-GAN's and Schöller et al.'s windowing
// and the constant-velocity predictors (see eth_ucy.h and docs/evaluation.md).
#include "sim/eval/eth_ucy.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "sim/util/atomic_file.h"
#include "sim/util/csv.h"
#include "sim/util/errors.h"

namespace cg {
namespace {

namespace fs = std::filesystem;

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// Limits on valid but hostile files (docs/evaluation.md, "Limits"): ETH/UCY's frame and
/// pedestrian ids are below 20,000 and its coordinates within 30 m. Frame ids up to 1e9 keep
/// every step count (frame difference / 10) an int.
constexpr double kMaxId = 1e9;
constexpr double kMaxCoordinate = 1e6;  // m, as scenes (docs/scenes.md)

double parse_number(const CsvField& f, const char* name, const std::string& path, int line, double max_abs) {
  double v = 0.0;
  const char* first = f.text.data();
  const char* last = first + f.text.size();
  if (!f.text.empty() && *first == '+') ++first;  // from_chars rejects a leading '+'
  const auto [ptr, ec] = std::from_chars(first, last, v);
  if (ec != std::errc() || ptr != last)
    throw InputError({path, line, f.column},
                     std::string(name) + " '" + std::string(f.text) +
                         "' is not a number; each line is `frame_id ped_id x y` in decimal numbers");
  if (!std::isfinite(v))
    throw InputError({path, line, f.column}, std::string(name) + " '" + std::string(f.text) +
                                                 "' is not finite; only finite numbers are allowed");
  if (std::abs(v) > max_abs)
    throw InputError({path, line, f.column}, std::string(name) + " '" + std::string(f.text) +
                                                 "' is out of range; allowed: -" + fmt(max_abs) + " to " +
                                                 fmt(max_abs));
  return v;
}

/// A piece of one pedestrian's track: rows sorted by frame.
struct Track {
  double ped = 0.0;
  std::vector<const EthUcyRow*> rows;
};

/// Every pedestrian's rows sorted by frame, by ascending pedestrian id; checks that each
/// track advances by exactly kEthUcyFrameStep frame ids.
std::vector<Track> tracks_of(const EthUcyFile& file) {
  std::map<double, Track> by_ped;
  for (const auto& r : file.rows) {
    auto& t = by_ped[r.ped];
    t.ped = r.ped;
    t.rows.push_back(&r);
  }
  std::vector<Track> out;
  for (auto& [ped, t] : by_ped) {
    std::stable_sort(t.rows.begin(), t.rows.end(),
                     [](const EthUcyRow* a, const EthUcyRow* b) { return a->frame < b->frame; });
    for (std::size_t k = 1; k < t.rows.size(); ++k) {
      const double gap = t.rows[k]->frame - t.rows[k - 1]->frame;
      if (gap != kEthUcyFrameStep)
        throw InputError({file.path, t.rows[k]->line, 1},
                         "pedestrian " + fmt(ped) + " goes from frame " + fmt(t.rows[k - 1]->frame) + " (line " +
                             std::to_string(t.rows[k - 1]->line) + ") to frame " + fmt(t.rows[k]->frame) +
                             "; a track's annotations must be " + fmt(kEthUcyFrameStep) + " frame ids apart");
    }
    out.push_back(std::move(t));
  }
  return out;
}

constexpr double kDt = kEthUcyFrameStep * kEthUcySecondsPerFrame;  // s between annotations

/// Appends one agent made of `rows` (sorted, contiguous) to `set`.
void add_agent(TrajectorySet& set, int episode, int agent, double first_frame,
               const std::vector<const EthUcyRow*>& rows, double radius, const std::string& path) {
  AgentTrajectory a;
  a.episode = episode;
  a.agent = agent;
  a.radius = radius;
  a.goal = rows.back()->position;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const double steps = (rows[k]->frame - first_frame) / kEthUcyFrameStep;
    if (steps != std::floor(steps))
      throw InputError({path, rows[k]->line, 1}, "frame " + fmt(rows[k]->frame) + " is not a multiple of " +
                                                     fmt(kEthUcyFrameStep) +
                                                     " frames after the episode's first frame " + fmt(first_frame) +
                                                     "; annotations must lie on one 10-frame grid");
    TrajectoryPoint p;
    p.step = static_cast<int>(steps);
    p.t = p.step * kDt;
    p.position = rows[k]->position;
    if (rows.size() >= 2) {
      const std::size_t a0 = k == 0 ? 0 : k - 1;  // v_0 uses the first observed displacement
      p.velocity = (rows[a0 + 1]->position - rows[a0]->position) / kDt;
    }
    a.points.push_back(p);
  }
  set.trajectories.push_back(std::move(a));
}

/// Uniform in [0, 1) from the top 53 bits: fixed by the standard, unlike std::*_distribution.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
/// Standard normal by Box-Muller (one of the pair), reproducible across standard libraries.
double standard_normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform01(rng);  // (0, 1]
  const double u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace

EthUcyFile parse_eth_ucy(std::string_view text, const std::string& path) {
  EthUcyFile file;
  file.path = path;
  std::map<std::pair<double, double>, int> seen;  // (frame, ped) -> line
  CsvReader csv(text, path, CsvReader::kBlankRuns);
  while (csv.next()) {
    const int line_no = csv.line();
    const std::vector<CsvField>& fields = csv.fields();
    if (fields.size() != 4)
      csv.fail(fields.size() > 4 ? fields[4].column : csv.end_column(),
               "expected 4 fields, found " + std::to_string(fields.size()) +
                   "; each line is `frame_id ped_id x y` separated by tabs or spaces");
    EthUcyRow r;
    r.line = line_no;
    r.frame = parse_number(fields[0], "frame_id", path, line_no, kMaxId);
    r.ped = parse_number(fields[1], "ped_id", path, line_no, kMaxId);
    r.position.x = parse_number(fields[2], "x", path, line_no, kMaxCoordinate);
    r.position.y = parse_number(fields[3], "y", path, line_no, kMaxCoordinate);
    const auto [it, inserted] = seen.emplace(std::make_pair(r.frame, r.ped), line_no);
    if (!inserted)
      csv.fail(fields[1].column, "pedestrian " + fmt(r.ped) + " appears twice in frame " + fmt(r.frame) +
                                     " (first on line " + std::to_string(it->second) +
                                     "); one row per pedestrian per frame is allowed");
    file.rows.push_back(r);
  }
  return file;
}

EthUcyFile read_eth_ucy(const std::string& path) { return parse_eth_ucy(read_file(path), path); }

std::vector<std::string> eth_ucy_files(const std::string& path) {
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) return {path};
  if (!fs::is_directory(path, ec))
    throw InputError({path}, "no such file or folder; give an ETH/UCY .txt file or a folder of them");
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(path))
    if (e.is_regular_file() && e.path().extension() == ".txt") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  if (out.empty()) throw InputError({path}, "folder has no .txt files; ETH/UCY files end in .txt");
  return out;
}

ImportResult import_eth_ucy(const std::vector<EthUcyFile>& files, const ImportOptions& options, int first_episode) {
  if (!(options.radius > 0.0) || !std::isfinite(options.radius))
    throw std::invalid_argument("import_eth_ucy: radius must be a positive finite number of metres");
  if (!(options.window >= 0.0) || !std::isfinite(options.window))
    throw std::invalid_argument("import_eth_ucy: window must be >= 0 seconds");
  ImportResult result;
  int episode = first_episode;
  for (const auto& file : files) {
    const std::vector<Track> tracks = tracks_of(file);
    if (tracks.empty()) continue;
    // Window index of every row: all in window 0 for one episode per file.
    auto window_of = [&](double frame) -> long {
      return options.window > 0.0 ? static_cast<long>(std::floor(frame * kEthUcySecondsPerFrame / options.window)) : 0L;
    };
    // window -> pieces of tracks falling in it (tracks are visited by ascending ped id).
    std::map<long, std::vector<std::vector<const EthUcyRow*>>> windows;
    for (const auto& t : tracks) {
      std::size_t k = 0;
      while (k < t.rows.size()) {
        const long w = window_of(t.rows[k]->frame);
        std::vector<const EthUcyRow*> piece;
        while (k < t.rows.size() && window_of(t.rows[k]->frame) == w) piece.push_back(t.rows[k++]);
        if (static_cast<int>(piece.size()) >= std::max(1, options.min_points)) windows[w].push_back(std::move(piece));
      }
    }
    for (const auto& [w, pieces] : windows) {
      double first = pieces.front().front()->frame, last = first;
      for (const auto& p : pieces) {
        first = std::min(first, p.front()->frame);
        last = std::max(last, p.back()->frame);
      }
      int agent = 0;
      for (const auto& p : pieces) add_agent(result.set, episode, agent++, first, p, options.radius, file.path);
      result.episodes.push_back({episode, file.path, first, last, agent});
      ++episode;
    }
  }
  return result;
}

namespace {
/// The file's distinct frame ids, ascending.
std::vector<double> distinct_frames(const EthUcyFile& file) {
  std::vector<double> frames;
  for (const auto& r : file.rows) frames.push_back(r.frame);
  std::sort(frames.begin(), frames.end());
  frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
  return frames;
}
}  // namespace

std::vector<SganWindow> sgan_windows(const EthUcyFile& file, const SganOptions& o) {
  const int len = o.obs_len + o.pred_len;
  if (o.obs_len < 2 || o.pred_len < 1 || o.skip < 1)
    throw std::invalid_argument("sgan_windows: need obs_len >= 2, pred_len >= 1, skip >= 1");
  const std::vector<double> frames = distinct_frames(file);
  auto frame_index = [&](double f) {
    return static_cast<int>(std::lower_bound(frames.begin(), frames.end(), f) - frames.begin());
  };
  // Per pedestrian: (frame index, position) sorted by frame index.
  std::map<double, std::vector<std::pair<int, Vec2>>> by_ped;
  std::vector<std::vector<double>> peds_in_frame(frames.size());
  for (const auto& r : file.rows) {
    const int fi = frame_index(r.frame);
    by_ped[r.ped].emplace_back(fi, r.position);
    peds_in_frame[fi].push_back(r.ped);
  }
  for (auto& [ped, v] : by_ped)
    std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (auto& p : peds_in_frame) std::sort(p.begin(), p.end());

  std::vector<SganWindow> out;
  const int num_frames = static_cast<int>(frames.size());
  for (int s = 0; s + len <= num_frames; s += o.skip) {
    SganWindow w;
    w.file = file.path;
    w.start = s;
    w.frames.assign(frames.begin() + s, frames.begin() + s + len);
    // A fully present pedestrian has a row in the window's first frame.
    for (double ped : peds_in_frame[s]) {
      const auto& v = by_ped[ped];
      auto it = std::lower_bound(v.begin(), v.end(), s, [](const auto& e, int f) { return e.first < f; });
      const auto j = static_cast<std::size_t>(it - v.begin());
      if (j + len > v.size()) continue;
      bool full = true;
      for (int k = 0; k < len && full; ++k) full = v[j + k].first == s + k;
      if (!full) continue;
      SganTrack t;
      t.ped = ped;
      for (int k = 0; k < len; ++k) t.positions.push_back(v[j + k].second);
      w.tracks.push_back(std::move(t));
    }
    if (static_cast<int>(w.tracks.size()) > o.min_ped) out.push_back(std::move(w));
  }
  return out;
}

std::vector<SganWindow> track_windows(const EthUcyFile& file, const TrackWindowOptions& o) {
  const int len = o.obs_len + o.pred_len;  // Schöller's sequence_length
  if (o.obs_len < 2 || o.pred_len < 1 || o.min_length <= o.obs_len || o.min_length > len)
    throw std::invalid_argument(
        "track_windows: need obs_len >= 2, pred_len >= 1, obs_len < min_length <= obs_len + pred_len");
  const std::vector<double> frames = distinct_frames(file);
  auto frame_index = [&](double f) {
    return static_cast<int>(std::lower_bound(frames.begin(), frames.end(), f) - frames.begin());
  };
  auto window = [&](const Track& t, std::size_t first, std::size_t count) {
    SganWindow w;
    w.file = file.path;
    w.start = frame_index(t.rows[first]->frame);
    SganTrack s;
    s.ped = t.ped;
    for (std::size_t k = first; k < first + count; ++k) {
      w.frames.push_back(t.rows[k]->frame);
      s.positions.push_back(t.rows[k]->position);
    }
    w.tracks.push_back(std::move(s));
    return w;
  };
  std::vector<SganWindow> out;
  for (const Track& t : tracks_of(file)) {  // by ascending pedestrian id; gaps are InputErrors
    const std::size_t n = t.rows.size();
    const auto min_length = static_cast<std::size_t>(o.min_length);
    const auto seq = static_cast<std::size_t>(len);
    if (n < min_length) continue;  // too short to give anything
    if (o.slicing == TrackSlicing::Initial) {
      if (n <= seq) {  // the whole track is one window
        out.push_back(window(t, 0, n));
        continue;
      }
      // Sliding windows of up to seq points, step 1; near the end they shrink, and only those
      // with MORE than min_length points are kept (starts 0 .. n - min_length - 1).
      for (std::size_t i = 0; i + min_length < n; ++i) out.push_back(window(t, i, std::min(seq, n - i)));
    } else {
      // Every track slides; windows with at least min_length points (starts 0 .. n - min_length).
      for (std::size_t i = 0; i + min_length <= n; ++i) out.push_back(window(t, i, std::min(seq, n - i)));
    }
  }
  return out;
}

std::vector<Vec2> constant_velocity_prediction(const SganTrack& track, int obs_len, int pred_len, double angle) {
  const Vec2 last = track.positions.at(obs_len - 1);
  const Vec2 d = last - track.positions.at(obs_len - 2);  // m per step
  const double c = std::cos(angle), s = std::sin(angle);
  const Vec2 rd{c * d.x - s * d.y, s * d.x + c * d.y};
  std::vector<Vec2> pred;
  pred.reserve(pred_len);
  for (int k = 1; k <= pred_len; ++k) pred.push_back(last + rd * static_cast<double>(k));
  return pred;
}

int future_steps(const SganTrack& track, int obs_len, int pred_len) {
  return std::min(pred_len, static_cast<int>(track.positions.size()) - obs_len);
}

DisplacementErrors prediction_errors(const std::vector<Vec2>& prediction, const SganTrack& track, int obs_len,
                                     int pred_len) {
  const int steps = future_steps(track, obs_len, pred_len);  // the mask's valid length T
  if (steps < 1) throw std::invalid_argument("prediction_errors: the track has no point after the observed ones");
  DisplacementErrors e;
  for (int k = 0; k < steps; ++k) {
    const double d = norm(prediction.at(k) - track.positions.at(obs_len + k));
    e.ade += d;
    if (k == steps - 1) e.fde = d;
  }
  e.ade /= steps;
  return e;
}

void add_present_pedestrians(const EthUcyFile& file, std::vector<SganWindow>& windows, int at) {
  std::map<std::pair<double, double>, Vec2> where;  // (frame, ped) -> position (m)
  std::map<double, std::vector<double>> peds_at;    // frame -> its pedestrians
  for (const auto& r : file.rows) {
    where[{r.frame, r.ped}] = r.position;
    peds_at[r.frame].push_back(r.ped);
  }
  for (auto& [frame, peds] : peds_at) std::sort(peds.begin(), peds.end());
  for (auto& w : windows) {
    if (at < 0 || at >= static_cast<int>(w.frames.size()))
      throw std::invalid_argument("add_present_pedestrians: frame index " + std::to_string(at) +
                                  " outside a window of " + std::to_string(w.frames.size()) + " frames");
    w.present.clear();
    w.present_from = at;
    const auto it = peds_at.find(w.frames[static_cast<std::size_t>(at)]);
    if (it == peds_at.end()) continue;
    for (double ped : it->second) {
      SganTrack t;
      t.ped = ped;
      for (std::size_t k = static_cast<std::size_t>(at); k < w.frames.size(); ++k) {
        const auto p = where.find({w.frames[k], ped});
        if (p == where.end()) break;  // the track ended (tracks have no gaps)
        t.positions.push_back(p->second);
      }
      w.present.push_back(std::move(t));
    }
  }
}

double observed_speed(const SganTrack& track, int obs_len) {
  if (obs_len < 2 || static_cast<int>(track.positions.size()) < obs_len)
    throw std::invalid_argument("observed_speed: need obs_len >= 2 observed points");
  double path = 0.0;  // m
  for (int k = 1; k < obs_len; ++k) path += norm(track.positions[k] - track.positions[k - 1]);
  return path / ((obs_len - 1) * kDt);
}

double PredictionSpeed::of(const SganTrack& track, int obs_len) const {
  return std::clamp(observed_speed(track, obs_len), min, max);
}

Vec2 true_endpoint(const SganTrack& track, int obs_len, int pred_len) {
  const int steps = future_steps(track, obs_len, pred_len);
  if (steps < 1) throw std::invalid_argument("true_endpoint: the track has no point after the observed ones");
  return track.positions.at(obs_len + steps - 1);
}

std::vector<Vec2> straight_line_prediction(const SganTrack& track, int obs_len, int pred_len, double speed) {
  const Vec2 from = track.positions.at(obs_len - 1);
  const Vec2 to = true_endpoint(track, obs_len, pred_len);
  const double distance = norm(to - from);  // m
  const Vec2 dir = distance > 0.0 ? (to - from) / distance : Vec2{};
  std::vector<Vec2> pred;
  pred.reserve(pred_len);
  for (int k = 1; k <= pred_len; ++k) pred.push_back(from + dir * std::min(k * speed * kDt, distance));
  return pred;
}

SganSceneResult pool_sample_errors(const std::vector<std::vector<DisplacementErrors>>& samples, BestOfK best,
                                   int windows, const std::string& scene_name) {
  SganSceneResult r;
  r.scene = scene_name;
  r.windows = windows;
  double sum_ade = 0.0, sum_fde = 0.0, sum_fde_ind = 0.0;
  for (const auto& ks : samples) {
    if (ks.empty()) throw std::invalid_argument("pool_sample_errors: a trajectory without samples");
    DisplacementErrors by_ade = ks.front(), by_fde = ks.front();
    for (const auto& e : ks) {
      if (e.ade < by_ade.ade) by_ade = e;
      if (e.fde < by_fde.fde) by_fde = e;
    }
    sum_ade += by_ade.ade;
    sum_fde += best == BestOfK::Independent ? by_fde.fde : by_ade.fde;
    sum_fde_ind += by_fde.fde;
    ++r.trajectories;
  }
  if (r.trajectories == 0) {
    r.ade = r.fde = r.fde_independent_min = std::numeric_limits<double>::quiet_NaN();  // null in JSON
  } else {
    r.ade = sum_ade / r.trajectories;
    r.fde = sum_fde / r.trajectories;
    r.fde_independent_min = sum_fde_ind / r.trajectories;
  }
  return r;
}

SganSceneResult evaluate_straight_line(const std::vector<SganWindow>& windows, const SganOptions& sgan,
                                       const PredictionSpeed& speed, const std::string& scene_name) {
  std::vector<std::vector<DisplacementErrors>> errors;
  for (const auto& w : windows)
    for (const auto& t : w.tracks)
      errors.push_back(
          {prediction_errors(straight_line_prediction(t, sgan.obs_len, sgan.pred_len, speed.of(t, sgan.obs_len)), t,
                             sgan.obs_len, sgan.pred_len)});
  return pool_sample_errors(errors, BestOfK::MinAde, static_cast<int>(windows.size()), scene_name);
}

SganSceneResult evaluate_cvm(const std::vector<SganWindow>& windows, const SganOptions& sgan, const CvmOptions& cvm,
                             const std::string& scene_name) {
  if (cvm.samples < 1) throw std::invalid_argument("evaluate_cvm: samples must be >= 1");
  std::mt19937_64 rng(cvm.seed);
  const double sigma = cvm.angle_std_deg * std::numbers::pi / 180.0;  // rad
  std::vector<std::vector<DisplacementErrors>> errors;                // [trajectory][sample]
  for (const auto& w : windows) {
    for (const auto& t : w.tracks) {
      auto& ks = errors.emplace_back();
      for (int k = 0; k < cvm.samples; ++k) {
        const double angle = cvm.samples == 1 ? 0.0 : sigma * standard_normal(rng);
        ks.push_back(prediction_errors(constant_velocity_prediction(t, sgan.obs_len, sgan.pred_len, angle), t,
                                       sgan.obs_len, sgan.pred_len));
      }
    }
  }
  return pool_sample_errors(errors, cvm.best, static_cast<int>(windows.size()), scene_name);
}

}  // namespace cg
