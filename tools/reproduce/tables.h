#pragma once
// Tables of `crowdgail reproduce`: per-test-case metric files, aggregation across test cases
// and across training seeds, and the CSV / Markdown the report is made of.
//
// Statistics (all population standard deviations, as sim/eval/metrics.h):
//   per seed s:   v_s = the seed's summary value (ADE mean over its test cases, success
//                 rate, step-weighted comfort rate, minimum separation, ...);
//   mean        = (1/K) sum_s v_s                 (= the pooled mean for per-case means,
//                                                   every seed has the same test cases);
//   std_seeds   = std of v_s over the K training seeds (0 when K = 1 or a baseline);
//   std_cases   = std of the per-test-case values pooled over all seeds (for rates the
//                 std of the 0/1 outcome).
// min_separation is the minimum surface distance over the whole test set (one number per
// seed; its chart std is std_seeds); closest_approach is the mean over test cases of each
// case's minimum (std across cases as usual).
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sim/eval/metrics.h"

namespace cg::reproduce {

/// One evaluation of one method (one training seed, or the single run of a baseline).
struct SeedRun {
  int seed = 0;                          ///< training seed (0 for baselines).
  std::vector<TrajectoryMetrics> items;  ///< one per test (episode, agent).
  MetricsSummary summary;                ///< summarize(items).
};

/// Every evaluation of one method.
struct MethodRuns {
  std::string key;    ///< "memorygail", "orca", "memorygail_joint", ...
  std::string label;  ///< the name in tables and figures ("MemoryGAIL").
  bool learned = false;
  std::vector<SeedRun> runs;
};

/// Metric names: success_rate, collision_rate, timeout_rate, goal_reach_rate (the paper's
/// success: final position at the goal, collisions not subtracted), ade (m), fde (m), mse (m^2),
/// comfort_violation_step_rate, min_separation (m), closest_approach (m), path_length_ratio,
/// time_to_goal (s).
struct Stat {
  double mean = 0, std_cases = 0, std_seeds = 0;
  int cases = 0, seeds = 0;
};
/// Throws std::invalid_argument for an unknown metric.
Stat metric_stat(const MethodRuns& m, std::string_view metric);

/// Per-test-case metrics as CSV (episode,agent,outcome,ade,fde,mse,path_length_ratio,
/// time_to_goal,expert_time_to_goal,steps,violation_steps,collision_steps,min_separation,
/// goal_reached),
/// doubles printed to round-trip.
std::string items_csv(const std::vector<TrajectoryMetrics>& items);
/// Parses items_csv's output; nullopt when the text is not such a file (the stage is redone).
std::optional<std::vector<TrajectoryMetrics>> parse_items_csv(std::string_view text);

/// The renderer's chart format (render/figure.h read_chart_csv): method,metric,mean,std
/// with std = std_cases (std_seeds for min_separation), then std_seeds,cases,seeds.
std::string chart_csv(const std::vector<const MethodRuns*>& methods, const std::vector<std::string>& metrics);

/// Paper's Table 1 success rates by method label (GAIL-TRPO 0.11, GAIL-PPO 0.48,
/// GAIL-PPO-Padding 0.55, MemoryGAIL 0.82, Social-GAN 0 for its open-loop row, the paper's
/// protocol); nullopt when the paper has none.
std::optional<double> paper_success(std::string_view label);

/// Table 1: every method (and Social-GAN as "not run" when no Social-GAN row is among them) with the paper's reported success rate,
/// the paper's success definition measured on our runs (goal_reach_rate) and ours.
std::string table1_csv(const std::vector<const MethodRuns*>& methods);
std::string table1_md(const std::vector<const MethodRuns*>& methods);
/// Every metric of every method as a Markdown table ("mean ± std_cases (± std_seeds)").
std::string metrics_md(const std::vector<const MethodRuns*>& methods);
/// A chart CSV's rows as a Markdown table.
std::string chart_md(const std::vector<const MethodRuns*>& methods, const std::vector<std::string>& metrics);

}  // namespace cg::reproduce
