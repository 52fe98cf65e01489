// Stage 5 of `crowdgail reproduce`: Table 1, the figures' CSVs and the report's Markdown
// tables, from the evaluations (stages.h; statistics in tables.h).
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// The evaluated methods among `keys`, in that order. With `relabelled`, copies of them
/// named `labels` (kept alive in `relabelled`) instead.
std::vector<const MethodRuns*> pick(const std::map<std::string, MethodRuns>& all, const std::vector<std::string>& keys,
                                    std::vector<MethodRuns>* relabelled = nullptr,
                                    const std::vector<std::string>& labels = {}) {
  std::vector<const MethodRuns*> out;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    auto it = all.find(keys[i]);
    if (it == all.end() || it->second.runs.empty()) continue;
    if (relabelled && i < labels.size()) {
      relabelled->push_back(it->second);
      relabelled->back().label = labels[i];
    } else {
      out.push_back(&it->second);
    }
  }
  if (relabelled)
    for (const auto& m : *relabelled) out.push_back(&m);
  return out;
}

}  // namespace

Tables write_tables(Run& run) {
  Tables t;
  const auto t1 = pick(run.methods, kTable1Keys);
  write_if_changed(run.path("table1.csv"), table1_csv(t1));
  t.table1_md = table1_md(t1);
  write_if_changed(run.path("table1.md"),
                   "# Table 1: success rate on circle crossing (10 test episodes x 5 agents)\n\n" + t.table1_md);
  const std::vector<std::string> adefde = {"ade", "fde"};
  const auto f3 = pick(run.methods, kFigure3Keys);
  write_if_changed(run.path("figure3.csv"), chart_csv(f3, adefde));
  t.figure3_md = chart_md(f3, adefde);
  const auto f4 = pick(run.methods, kFigure4Keys);
  write_if_changed(run.path("figure4.csv"), chart_csv(f4, adefde));
  t.figure4_md = chart_md(f4, adefde);
  std::vector<MethodRuns> relabelled;
  relabelled.reserve(kSocialKeys.size());
  const auto so = pick(run.methods, kSocialKeys, &relabelled, kSocialLabels);
  write_if_changed(run.path("social.csv"), chart_csv(so, kSocialMetrics));
  t.social_md = chart_md(so, kSocialMetrics);
  std::vector<std::string> every;
  for (const auto& k : kTable1Keys) every.push_back(k);
  every.push_back("memorygail_joint");
  every.push_back("straight_line_joint");
  t.metrics_md = metrics_md(pick(run.methods, every));
  if (!run.eth.empty()) {
    const auto e = pick(run.eth, kEthKeys);
    write_if_changed(run.path("eth_ucy.csv"), chart_csv(e, kEthMetrics));
    t.eth_md = chart_md(e, kEthMetrics);
    t.eth_metrics_md = metrics_md(e);
  }
  if (!run.human.empty()) t.human_md = human_tables(run);
  if (!run.sgan_eth.empty()) t.sgan_eth_md = sgan_eth_tables(run);
  return t;
}

}  // namespace cg::reproduce
