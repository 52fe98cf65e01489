// Aggregation and tables of `crowdgail reproduce` (see tables.h for the statistics).
#include "tools/reproduce/tables.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "sim/util/csv.h"
#include "sim/util/errors.h"
#include "tools/reproduce/protocol.h"

namespace cg::reproduce {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The value of `metric` for one test case (NaN where the case does not count).
double case_value(const TrajectoryMetrics& t, std::string_view metric) {
  if (metric == "success_rate") return t.outcome == Outcome::Success ? 1.0 : 0.0;
  if (metric == "collision_rate") return t.outcome == Outcome::Collision ? 1.0 : 0.0;
  if (metric == "timeout_rate") return t.outcome == Outcome::Timeout ? 1.0 : 0.0;
  if (metric == "goal_reach_rate") return t.goal_reached ? 1.0 : 0.0;
  if (metric == "ade") return t.ade;
  if (metric == "fde") return t.fde;
  if (metric == "mse") return t.mse;
  if (metric == "path_length_ratio") return t.path_length_ratio;
  if (metric == "time_to_goal") return t.outcome == Outcome::Success ? t.time_to_goal : kNaN;
  if (metric == "comfort_violation_step_rate")
    return t.separation.steps > 0 ? static_cast<double>(t.separation.violation_steps) / t.separation.steps : kNaN;
  if (metric == "min_separation" || metric == "closest_approach") return t.separation.min_separation;
  throw std::invalid_argument("unknown metric '" + std::string(metric) + "'");
}

/// A minimum over the whole test set: one number per seed, so its spread is across seeds.
bool extremal(std::string_view metric) { return metric == "min_separation"; }

/// The value of `metric` for one seed's evaluation (its summary's).
double seed_value(const MetricsSummary& s, std::string_view metric) {
  if (metric == "success_rate") return s.success_rate;
  if (metric == "collision_rate") return s.collision_rate;
  if (metric == "timeout_rate") return s.timeout_rate;
  if (metric == "goal_reach_rate") return s.goal_reach_rate;
  if (metric == "ade") return s.ade.mean;
  if (metric == "fde") return s.fde.mean;
  if (metric == "mse") return s.mse.mean;
  if (metric == "path_length_ratio") return s.path_length_ratio.mean;
  if (metric == "time_to_goal") return s.time_to_goal.mean;
  if (metric == "comfort_violation_step_rate") return s.comfort_violation_step_rate;
  if (metric == "min_separation") return s.min_separation;
  if (metric == "closest_approach") return s.min_separation_per_trajectory.mean;
  throw std::invalid_argument("unknown metric '" + std::string(metric) + "'");
}

/// Shortest text that reads back as the same double ("nan", "inf" for non-finite).
std::string num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  for (int p = 6; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

/// Fixed-point text for tables; "—" for non-finite values.
std::string fixed(double v, int digits = 3) {
  if (!std::isfinite(v)) return "—";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string mean_pm(const Stat& s, int digits = 3, bool cases = true) {
  if (s.seeds == 0) return "—";
  std::string r = fixed(s.mean, digits);
  if (cases && std::isfinite(s.std_cases)) r += " ± " + fixed(s.std_cases, digits);
  if (s.seeds > 1) r += " (± " + fixed(s.std_seeds, digits) + ")";
  return r;
}

bool parse_double(std::string_view text, double& v) {
  const std::string s(text);
  if (s.empty()) return false;
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

bool parse_int(std::string_view s, int& v) {
  double d = 0;
  if (!parse_double(s, d) || d != std::floor(d) || std::abs(d) > 2e9) return false;
  v = static_cast<int>(d);
  return true;
}

const char* kItemsHeader =
    "episode,agent,outcome,ade,fde,mse,path_length_ratio,time_to_goal,expert_time_to_goal,steps,violation_steps,"
    "collision_steps,min_separation,goal_reached";

/// Some method is a Social-GAN row (stage_sgan.cpp); else Table 1 lists it as not run.
bool has_social_gan(const std::vector<const MethodRuns*>& methods) {
  for (const MethodRuns* m : methods)
    if (m->key == kSganOpenLoopKey || m->key == kSganRecedingKey) return true;
  return false;
}

}  // namespace

Stat metric_stat(const MethodRuns& m, std::string_view metric) {
  Stat st;
  std::vector<double> per_seed, per_case;
  for (const SeedRun& r : m.runs) {
    per_seed.push_back(seed_value(r.summary, metric));
    for (const TrajectoryMetrics& t : r.items) per_case.push_back(case_value(t, metric));
  }
  const MeanStd seeds = mean_std(per_seed);
  const MeanStd cases = mean_std(per_case);
  st.mean = seeds.mean;
  st.std_seeds = seeds.n > 1 ? seeds.std : 0.0;
  st.std_cases = cases.std;
  st.seeds = static_cast<int>(m.runs.size());
  st.cases = cases.n;
  return st;
}

std::string items_csv(const std::vector<TrajectoryMetrics>& items) {
  std::ostringstream o;
  o << kItemsHeader << "\n";
  for (const TrajectoryMetrics& t : items) {
    o << t.episode << ',' << t.agent << ',' << to_string(t.outcome) << ',' << num(t.ade) << ',' << num(t.fde) << ','
      << num(t.mse) << ',' << num(t.path_length_ratio) << ',' << num(t.time_to_goal) << ','
      << num(t.expert_time_to_goal) << ',' << t.separation.steps << ',' << t.separation.violation_steps << ','
      << t.separation.collision_steps << ',' << num(t.separation.min_separation) << ',' << (t.goal_reached ? 1 : 0)
      << "\n";
  }
  return o.str();
}

std::optional<std::vector<TrajectoryMetrics>> parse_items_csv(std::string_view text) {
  if (text.empty() || text.back() != '\n') return std::nullopt;  // every line ends in '\n'
  std::vector<TrajectoryMetrics> items;
  try {
    CsvReader csv(text, "items.csv");
    if (!csv.next() || csv.line_text() != kItemsHeader) return std::nullopt;
    while (csv.next()) {
      const std::vector<CsvField>& f = csv.fields();
      if (f.size() != 14) return std::nullopt;
      TrajectoryMetrics t;
      bool ok = parse_int(f[0].text, t.episode) && parse_int(f[1].text, t.agent);
      if (f[2].text == to_string(Outcome::Success)) t.outcome = Outcome::Success;
      else if (f[2].text == to_string(Outcome::Collision)) t.outcome = Outcome::Collision;
      else if (f[2].text == to_string(Outcome::Timeout)) t.outcome = Outcome::Timeout;
      else ok = false;
      ok = ok && parse_double(f[3].text, t.ade) && parse_double(f[4].text, t.fde) && parse_double(f[5].text, t.mse) &&
           parse_double(f[6].text, t.path_length_ratio) && parse_double(f[7].text, t.time_to_goal) &&
           parse_double(f[8].text, t.expert_time_to_goal) && parse_int(f[9].text, t.separation.steps) &&
           parse_int(f[10].text, t.separation.violation_steps) && parse_int(f[11].text, t.separation.collision_steps) &&
           parse_double(f[12].text, t.separation.min_separation) && (f[13].text == "0" || f[13].text == "1");
      if (!ok) return std::nullopt;
      t.goal_reached = f[13].text == "1";
      items.push_back(t);
    }
  } catch (const InputError&) {
    return std::nullopt;  // a line too long or with too many fields
  }
  if (items.empty()) return std::nullopt;
  return items;
}

std::string chart_csv(const std::vector<const MethodRuns*>& methods, const std::vector<std::string>& metrics) {
  std::ostringstream o;
  o << "method,metric,mean,std,std_seeds,cases,seeds\n";
  for (const std::string& metric : metrics)
    for (const MethodRuns* m : methods) {
      const Stat s = metric_stat(*m, metric);
      o << m->label << ',' << metric << ',' << num(s.mean) << ',' << num(extremal(metric) ? s.std_seeds : s.std_cases)
        << ',' << num(s.std_seeds) << ',' << s.cases << ',' << s.seeds << "\n";
    }
  return o.str();
}

std::optional<double> paper_success(std::string_view label) {
  if (label == "GAIL-TRPO") return 0.11;
  if (label == "GAIL-PPO") return 0.48;
  if (label == "GAIL-PPO-Padding") return 0.55;
  if (label == "MemoryGAIL") return 0.82;
  if (label == "Social-GAN" || label == kSganOpenLoopLabel) return 0.0;  // the paper's protocol only
  return std::nullopt;
}

std::string table1_csv(const std::vector<const MethodRuns*>& methods) {
  std::ostringstream o;
  // goal_reach_rate: the paper's success definition (final position at the goal, collisions not
  // subtracted) measured on our runs, beside ours (success_rate: reached and never collided).
  o << "method,paper_success_rate,success_rate,success_std_seeds,collision_rate,timeout_rate,goal_reach_rate,seeds,"
       "cases,note\n";
  for (const MethodRuns* m : methods) {
    const auto paper = paper_success(m->label);
    const Stat s = metric_stat(*m, "success_rate");
    o << m->label << ',' << (paper ? num(*paper) : "") << ',' << num(s.mean) << ',' << num(s.std_seeds) << ','
      << num(metric_stat(*m, "collision_rate").mean) << ',' << num(metric_stat(*m, "timeout_rate").mean) << ','
      << num(metric_stat(*m, "goal_reach_rate").mean) << ',' << s.seeds << ',' << s.cases << ',' << (m->learned ? "learned" : "baseline") << "\n";
  }
  if (!has_social_gan(methods))
    o << "Social-GAN," << num(*paper_success("Social-GAN")) << ",,,,,,0,0,not run\n";
  return o.str();
}

std::string table1_md(const std::vector<const MethodRuns*>& methods) {
  std::ostringstream o;
  // Two success definitions, each labelled: the paper's (final position within the goal radius,
  // collisions not subtracted), measured on our runs, and ours (goal reached without any contact).
  o << "| method | paper success (paper's runs) | goal reached (paper's definition) | our success (no contact) | "
       "± seeds | collision | timeout | seeds × cases |\n"
       "|---|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const MethodRuns* m : methods) {
    const auto paper = paper_success(m->label);
    const Stat s = metric_stat(*m, "success_rate");
    o << "| " << m->label << " | " << (paper ? fixed(*paper, 2) : "—") << " | "
      << fixed(metric_stat(*m, "goal_reach_rate").mean) << " | **" << fixed(s.mean) << "** | "
      << (s.seeds > 1 ? fixed(s.std_seeds) : "—") << " | " << fixed(metric_stat(*m, "collision_rate").mean) << " | "
      << fixed(metric_stat(*m, "timeout_rate").mean) << " | " << s.seeds << " × " << s.cases / std::max(1, s.seeds)
      << " |\n";
  }
  if (!has_social_gan(methods)) o << "| Social-GAN | 0.00 | not run | — | — | — | — | — |\n";
  return o.str();
}

std::string metrics_md(const std::vector<const MethodRuns*>& methods) {
  struct Col {
    const char* metric;
    const char* head;
    int digits;
  };
  const Col cols[] = {{"success_rate", "success", 3},
                      {"goal_reach_rate", "goal reached (paper's success)", 3},
                      {"collision_rate", "collision", 3},
                      {"timeout_rate", "timeout", 3},
                      {"ade", "ADE (m)", 3},
                      {"fde", "FDE (m)", 3},
                      {"mse", "MSE (m²)", 3},
                      {"comfort_violation_step_rate", "comfort step rate", 3},
                      {"min_separation", "min sep. (m)", 3},
                      {"closest_approach", "closest approach (m)", 3},
                      {"path_length_ratio", "path ratio", 2},
                      {"time_to_goal", "time to goal (s)", 2}};
  std::ostringstream o;
  o << "| method |";
  for (const Col& c : cols) o << ' ' << c.head << " |";
  o << "\n|---|";
  for (std::size_t i = 0; i < std::size(cols); ++i) o << "---|";
  o << "\n";
  for (const MethodRuns* m : methods) {
    o << "| " << m->label << " |";
    for (const Col& c : cols) {
      const Stat s = metric_stat(*m, c.metric);
      // Rates and extrema: the mean over seeds (± seeds); per-case spreads of 0/1 outcomes say little.
      const bool per_case = std::string_view(c.metric) == "ade" || std::string_view(c.metric) == "fde" ||
                            std::string_view(c.metric) == "mse" || std::string_view(c.metric) == "path_length_ratio" ||
                            std::string_view(c.metric) == "time_to_goal" ||
                            std::string_view(c.metric) == "closest_approach";
      std::string cell = per_case ? mean_pm(s, c.digits) : fixed(s.mean, c.digits);
      if (!per_case && s.seeds > 1) cell += " (± " + fixed(s.std_seeds, c.digits) + ")";
      o << ' ' << cell << " |";
    }
    o << "\n";
  }
  return o.str();
}

std::string chart_md(const std::vector<const MethodRuns*>& methods, const std::vector<std::string>& metrics) {
  std::ostringstream o;
  o << "| method |";
  for (const auto& m : metrics) o << ' ' << m << " |";
  o << "\n|---|";
  for (std::size_t i = 0; i < metrics.size(); ++i) o << "---|";
  o << "\n";
  for (const MethodRuns* m : methods) {
    o << "| " << m->label << " |";
    for (const auto& metric : metrics) o << ' ' << mean_pm(metric_stat(*m, metric), 3, !extremal(metric)) << " |";
    o << "\n";
  }
  return o.str();
}

}  // namespace cg::reproduce
