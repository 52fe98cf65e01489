#pragma once
// Batches of Social-GAN windows (sim/eval/eth_ucy.h, sgan_windows) as the networks read them:
// the authors' seq_collate, pedestrian-major ((2T) x N, rows 2t, 2t+1 = step t), in metres.
#include <string>
#include <vector>

#include "learning/sgan/layers.h"
#include "sim/eval/eth_ucy.h"

namespace cg::sgan {

struct SganBatch {
  SceneRanges scenes;        ///< one per window, in the order given
  std::vector<int> windows;  ///< the window index of each scene
  Mat<float> obs_rel;        ///< (2 obs_len) x N: x_t - x_{t-1} over the observed steps, 0 at t = 0
  Mat<float> pred_rel;       ///< (2 pred_len) x N: the true future displacements (x_obs - x_{obs-1} first)
  Mat<float> traj_rel;       ///< (2 (obs_len + pred_len)) x N: [obs_rel; pred_rel]
  Mat<float> last_pos;       ///< 2 x N: x_{obs_len - 1}
  Mat<float> first_pos;      ///< 2 x N: x_0
  Index peds() const { return obs_rel.cols(); }
};

/// The windows `which` (indices into `windows`, each with obs_len + pred_len positions per track).
SganBatch make_batch(const std::vector<SganWindow>& windows, const std::vector<int>& which, int obs_len,
                     int pred_len);

/// Social-GAN's windows of every file of `dir` (eth_ucy_files: the *.txt sorted by name), in
/// that order: the authors' TrajectoryDataset over one folder.
std::vector<SganWindow> folder_windows(const std::string& dir, const SganOptions& options);

/// Social-GAN's windows of a trajectory file (crowdgail expert --out): each episode is one
/// recording, its steps the frames and its agents the pedestrians (`ped` = agent id), so an
/// agent is in a window when it has a row at each of the window's obs_len + pred_len steps.
/// Episodes in file order; SganWindow::file is "episode E".
std::vector<SganWindow> trajectory_windows(const TrajectorySet& set, const SganOptions& options);

/// Pedestrians in all windows.
long count_trajectories(const std::vector<SganWindow>& windows);

}  // namespace cg::sgan
