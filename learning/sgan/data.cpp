// Batches of Social-GAN windows (data.h).
#include "learning/sgan/data.h"

#include <stdexcept>

namespace cg::sgan {

SganBatch make_batch(const std::vector<SganWindow>& windows, const std::vector<int>& which, int obs_len,
                     int pred_len) {
  const int L = obs_len + pred_len;
  Index n = 0;
  for (int w : which) n += static_cast<Index>(windows.at(static_cast<size_t>(w)).tracks.size());
  SganBatch b;
  b.traj_rel.setZero(2 * L, n);
  b.last_pos.resize(2, n);
  b.first_pos.resize(2, n);
  Index col = 0;
  for (int w : which) {
    const SganWindow& win = windows[static_cast<size_t>(w)];
    b.scenes.emplace_back(col, col + static_cast<Index>(win.tracks.size()));
    b.windows.push_back(w);
    for (const SganTrack& t : win.tracks) {
      if (static_cast<int>(t.positions.size()) != L)
        throw std::invalid_argument("make_batch: a track does not span obs_len + pred_len frames");
      for (int k = 1; k < L; ++k) {
        const Vec2 d = t.positions[static_cast<size_t>(k)] - t.positions[static_cast<size_t>(k - 1)];
        b.traj_rel(2 * k, col) = static_cast<float>(d.x);
        b.traj_rel(2 * k + 1, col) = static_cast<float>(d.y);
      }
      const Vec2 last = t.positions[static_cast<size_t>(obs_len - 1)], first = t.positions[0];
      b.last_pos.col(col) << static_cast<float>(last.x), static_cast<float>(last.y);
      b.first_pos.col(col) << static_cast<float>(first.x), static_cast<float>(first.y);
      ++col;
    }
  }
  b.obs_rel = b.traj_rel.topRows(2 * obs_len);
  b.pred_rel = b.traj_rel.bottomRows(2 * pred_len);
  return b;
}

std::vector<SganWindow> folder_windows(const std::string& dir, const SganOptions& options) {
  std::vector<SganWindow> all;
  for (const std::string& f : eth_ucy_files(dir)) {
    auto w = sgan_windows(read_eth_ucy(f), options);
    all.insert(all.end(), std::make_move_iterator(w.begin()), std::make_move_iterator(w.end()));
  }
  return all;
}

std::vector<SganWindow> trajectory_windows(const TrajectorySet& set, const SganOptions& options) {
  std::vector<SganWindow> all;
  for (int e : set.episodes()) {
    EthUcyFile file;  // the episode as a recording: frame = step, pedestrian = agent
    file.path = "episode " + std::to_string(e);
    for (const AgentTrajectory* a : set.episode(e))
      for (const TrajectoryPoint& p : a->points) file.rows.push_back({double(p.step), double(a->agent), p.position, 0});
    auto w = sgan_windows(file, options);
    all.insert(all.end(), std::make_move_iterator(w.begin()), std::make_move_iterator(w.end()));
  }
  return all;
}

long count_trajectories(const std::vector<SganWindow>& windows) {
  long n = 0;
  for (const SganWindow& w : windows) n += static_cast<long>(w.tracks.size());
  return n;
}

}  // namespace cg::sgan
