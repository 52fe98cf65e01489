// Trajectory CSV reader and writer (sim/trajectory.h).
// Reader (lines and fields: sim/util/csv.h): the header names the columns in any order;
// unknown columns are ignored so files from other tools load; blank lines and a UTF-8
// byte-order mark are skipped. Every
// problem is an InputError at "FILE:LINE:COLUMN" where COLUMN is the 1-based byte column of
// the offending field. Writer: shortest round-trip decimal (std::to_chars), so a written set
// reads back bit-identical; rows ordered by (episode, step, agent).
#include "sim/trajectory.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <tuple>

#include "sim/util/atomic_file.h"
#include "sim/util/csv.h"
#include "sim/util/errors.h"
#include "sim/util/parallel.h"

namespace cg {
namespace {

enum Col { kEpisode, kAgent, kStep, kT, kX, kY, kVx, kVy, kGoalX, kGoalY, kRadius, kGroup, kNumCols };
constexpr std::array<std::string_view, kNumCols> kColNames = {
    "episode", "agent", "step", "t", "x", "y", "vx", "vy", "goal_x", "goal_y", "radius", "group"};
constexpr int kNumRequired = kGroup;  // every column but `group` is required.
constexpr std::string_view kRequiredList = "episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius";
/// Columns a header may have (ours and other tools' ignored ones): far above any real file,
/// so a line of a million fields is refused at the header (docs/reliability.md, "Limits").
constexpr std::size_t kMaxColumns = 1024;

/// Text safe to quote in a message: printable ASCII, others as \xHH, at most 40 bytes.
std::string quote(std::string_view s) {
  static const char* hex = "0123456789abcdef";
  std::string q = "'";
  const std::size_t n = std::min<std::size_t>(s.size(), 40);
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f && c != '\'') {
      q += static_cast<char>(c);
    } else {
      q += "\\x";
      q += hex[c >> 4];
      q += hex[c & 15];
    }
  }
  if (s.size() > n) q += "...";
  return q + "'";
}

class Parser {
 public:
  Parser(const std::string& text, const std::string& path) : csv_(text, path) {}

  TrajectorySet run();

 private:
  struct Row {
    TrajectoryPoint point;
    Vec2 goal;
    double radius = 0;
    int group = -1;
    int episode = 0;
    int agent = 0;
    int line = 0;
    int step_column = 0;
  };

  [[noreturn]] void fail(int line, int column, const std::string& msg) const {
    throw InputError({csv_.path(), line, column}, msg);
  }
  double number(const CsvField& f, int col) const;
  int integer(const CsvField& f, int col, int min_value) const;

  CsvReader csv_;
};

double Parser::number(const CsvField& f, int col) const {
  const std::string_view name = kColNames[col];
  if (f.text.empty())
    fail(csv_.line(), f.column, "empty value in column '" + std::string(name) + "'; expected a number");
  std::string_view s = f.text;
  if (s.front() == '+') s.remove_prefix(1);  // from_chars rejects a leading '+'
  double v = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec == std::errc::result_out_of_range) {
    fail(csv_.line(), f.column,
         quote(f.text) + " in column '" + std::string(name) + "' is out of range; expected a finite number");
  }
  if (ec != std::errc() || ptr != s.data() + s.size() || s.empty()) {
    fail(csv_.line(), f.column, quote(f.text) + " in column '" + std::string(name) + "' is not a number");
  }
  if (!std::isfinite(v)) {
    fail(csv_.line(), f.column,
         quote(f.text) + " in column '" + std::string(name) + "' is not finite; expected a finite number");
  }
  return v;
}

int Parser::integer(const CsvField& f, int col, int min_value) const {
  const double v = number(f, col);
  const std::string_view name = kColNames[col];
  if (v != std::floor(v) || v < min_value || v > INT_MAX) {
    fail(csv_.line(), f.column,
         quote(f.text) + " in column '" + std::string(name) +
             "' is not allowed; expected an integer >= " + std::to_string(min_value));
  }
  return static_cast<int>(v);
}

TrajectorySet Parser::run() {
  if (!csv_.next()) fail(1, 1, "empty file; expected the header " + std::string(kRequiredList) + "[,group]");

  // Header: map each known column name to its field index.
  const std::vector<CsvField> fields = csv_.fields();
  const int header_line = csv_.line();
  if (fields.size() > kMaxColumns)
    fail(header_line, fields[kMaxColumns].column,
         "the header has " + std::to_string(fields.size()) + " columns; allowed: at most " +
             std::to_string(kMaxColumns));
  const int num_fields = static_cast<int>(fields.size());
  std::array<int, kNumCols> index;
  index.fill(-1);
  for (int i = 0; i < num_fields; ++i) {
    for (int c = 0; c < kNumCols; ++c) {
      if (fields[i].text != kColNames[c]) continue;
      if (index[c] >= 0) {
        fail(header_line, fields[i].column,
             "duplicate column '" + std::string(kColNames[c]) + "' (also column " +
                 std::to_string(fields[index[c]].column) + "); each column may appear once");
      }
      index[c] = i;
    }
  }
  for (int c = 0; c < kNumRequired; ++c) {
    if (index[c] < 0) {
      fail(header_line, 1,
           "missing column '" + std::string(kColNames[c]) + "'; required columns: " + std::string(kRequiredList) +
               " (any order), optional: group");
    }
  }
  const bool has_group = index[kGroup] >= 0;

  // Fields are checked in file order, so the first bad one on a line is reported.
  std::array<int, kNumCols> by_field_order;
  int num_known = 0;
  for (int c = 0; c < kNumCols; ++c)
    if (index[c] >= 0) by_field_order[num_known++] = c;
  std::sort(by_field_order.begin(), by_field_order.begin() + num_known,
            [&](int a, int b) { return index[a] < index[b]; });

  // Rows, grouped by (episode, agent).
  std::map<std::pair<int, int>, std::vector<Row>> groups;
  int rows = 0;
  while (csv_.next()) {
    const std::vector<CsvField>& row = csv_.fields();
    if (static_cast<int>(row.size()) != num_fields) {
      const int col = static_cast<int>(row.size()) > num_fields ? row[num_fields].column : csv_.end_column();
      fail(csv_.line(), col,
           "row has " + std::to_string(row.size()) + " fields; the header has " + std::to_string(num_fields));
    }
    Row r;
    std::array<double, kNumCols> v{};
    for (int j = 0; j < num_known; ++j) {
      const int c = by_field_order[j];
      const CsvField& f = row[index[c]];
      switch (c) {
        case kEpisode: v[c] = integer(f, c, 0); break;
        case kAgent: v[c] = integer(f, c, 0); break;
        case kStep: v[c] = integer(f, c, 0); break;
        case kGroup: v[c] = integer(f, c, -1); break;
        case kRadius: {
          v[c] = number(f, c);
          if (!(v[c] > 0))
            fail(csv_.line(), f.column,
                 quote(f.text) + " in column 'radius' is not allowed; expected a radius > 0 (m)");
          break;
        }
        default: v[c] = number(f, c); break;
      }
    }
    r.point.step = static_cast<int>(v[kStep]);
    r.point.t = v[kT];
    r.point.position = {v[kX], v[kY]};
    r.point.velocity = {v[kVx], v[kVy]};
    r.goal = {v[kGoalX], v[kGoalY]};
    r.radius = v[kRadius];
    r.group = has_group ? static_cast<int>(v[kGroup]) : -1;
    r.episode = static_cast<int>(v[kEpisode]);
    r.agent = static_cast<int>(v[kAgent]);
    r.line = csv_.line();
    r.step_column = row[index[kStep]].column;
    groups[{r.episode, r.agent}].push_back(r);
    ++rows;
  }
  if (rows == 0) {
    fail(csv_.line() + 1, 1, "no data rows; expected one row per agent per step after the header");
  }

  // Sort each agent's rows by step; report the earliest-in-file duplicate (episode, agent, step).
  const Row* dup = nullptr;
  const Row* dup_first = nullptr;
  for (auto& [key, rs] : groups) {
    std::stable_sort(rs.begin(), rs.end(), [](const Row& a, const Row& b) { return a.point.step < b.point.step; });
    for (std::size_t i = 1; i < rs.size(); ++i) {
      if (rs[i].point.step == rs[i - 1].point.step && (!dup || rs[i].line < dup->line)) {
        dup = &rs[i];
        dup_first = &rs[i - 1];
      }
    }
  }
  if (dup) {
    fail(dup->line, dup->step_column,
         "duplicate row for episode " + std::to_string(dup->episode) + ", agent " + std::to_string(dup->agent) +
             ", step " + std::to_string(dup->point.step) + " (first at line " + std::to_string(dup_first->line) +
             "); each (episode, agent, step) may appear once");
  }

  TrajectorySet set;
  set.has_group = has_group;
  set.trajectories.reserve(groups.size());
  for (const auto& [key, rs] : groups) {
    AgentTrajectory& tr = set.trajectories.emplace_back();
    tr.episode = key.first;
    tr.agent = key.second;
    tr.goal = rs.front().goal;
    tr.radius = rs.front().radius;
    tr.group = rs.front().group;
    tr.points.reserve(rs.size());
    for (const Row& r : rs) tr.points.push_back(r.point);
  }
  return set;
}

void append_number(std::string& out, double v) {
  char buf[32];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  out.append(buf, ptr);
}

void append_int(std::string& out, int v) {
  char buf[16];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, ptr);
}

}  // namespace

Lifetime recorded_lifetime(const AgentTrajectory& track, int end_step) {
  if (track.points.empty()) throw std::invalid_argument("recorded_lifetime: a trajectory without points");
  Lifetime life;
  life.enter_step = std::max(0, track.points.front().step);
  if (track.points.back().step < end_step) life.exit_step = std::max(life.enter_step, track.points.back().step);
  return life;
}

std::vector<int> TrajectorySet::episodes() const {
  std::vector<int> ids;
  for (const auto& tr : trajectories) {
    if (ids.empty() || ids.back() != tr.episode) ids.push_back(tr.episode);
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

std::vector<const AgentTrajectory*> TrajectorySet::episode(int episode_id) const {
  std::vector<const AgentTrajectory*> out;
  for (const auto& tr : trajectories) {
    if (tr.episode == episode_id) out.push_back(&tr);
  }
  std::sort(out.begin(), out.end(), [](auto* a, auto* b) { return a->agent < b->agent; });
  return out;
}

int TrajectorySet::end_step(int episode_id) const {
  if (const auto it = end_steps.find(episode_id); it != end_steps.end()) return it->second;
  int last = 0;  // a whole recording: its latest row
  for (const AgentTrajectory& t : trajectories)
    if (t.episode == episode_id && !t.points.empty()) last = std::max(last, t.points.back().step);
  return last;
}

double TrajectorySet::time_step() const {
  for (const auto& tr : trajectories) {
    if (tr.points.size() >= 2 && tr.points[1].step != tr.points[0].step) {
      return (tr.points[1].t - tr.points[0].t) / (tr.points[1].step - tr.points[0].step);
    }
  }
  return 0.0;
}

TrajectorySet parse_trajectory_csv(const std::string& text, const std::string& path) {
  return Parser(text, path).run();
}

TrajectorySet read_trajectory_csv(const std::string& path) { return parse_trajectory_csv(read_file(path), path); }

namespace {

/// One CSV row: a point of a trajectory.
struct Row {
  const AgentTrajectory* tr;
  const TrajectoryPoint* p;
};

/// True when trajectories are sorted by (episode, agent) with no pair repeated and every
/// trajectory's steps strictly increase: then (episode, step, agent) orders the rows without
/// ties, and a merge of each episode's trajectories gives the rows in that order.
bool merge_applies(const TrajectorySet& set) {
  for (std::size_t k = 0; k < set.trajectories.size(); ++k) {
    const AgentTrajectory& t = set.trajectories[k];
    if (k > 0) {
      const AgentTrajectory& prev = set.trajectories[k - 1];
      if (std::tie(prev.episode, prev.agent) >= std::tie(t.episode, t.agent)) return false;
    }
    for (std::size_t i = 1; i < t.points.size(); ++i)
      if (t.points[i - 1].step >= t.points[i].step) return false;
  }
  return true;
}

/// Rows by (episode, step, agent), ties in file order: the order a simulation produces them.
std::vector<Row> rows_in_order(const TrajectorySet& set) {
  std::vector<Row> rows;
  std::size_t total = 0;
  for (const auto& tr : set.trajectories) total += tr.points.size();
  rows.reserve(total);
  if (merge_applies(set)) {
    // Each episode's trajectories side by side, step by step (a handful per episode).
    for (std::size_t first = 0; first < set.trajectories.size();) {
      std::size_t last = first;
      while (last < set.trajectories.size() && set.trajectories[last].episode == set.trajectories[first].episode)
        ++last;
      std::vector<std::size_t> next(last - first, 0);
      while (true) {
        int step = INT_MAX;
        for (std::size_t k = first; k < last; ++k)
          if (next[k - first] < set.trajectories[k].points.size())
            step = std::min(step, set.trajectories[k].points[next[k - first]].step);
        if (step == INT_MAX) break;
        for (std::size_t k = first; k < last; ++k) {
          const AgentTrajectory& t = set.trajectories[k];
          if (next[k - first] < t.points.size() && t.points[next[k - first]].step == step)
            rows.push_back({&t, &t.points[next[k - first]++]});
        }
      }
      first = last;
    }
    return rows;
  }
  for (const auto& tr : set.trajectories)
    for (const auto& p : tr.points) rows.push_back({&tr, &p});
  std::stable_sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) {
    return std::tie(a.tr->episode, a.p->step, a.tr->agent) < std::tie(b.tr->episode, b.p->step, b.tr->agent);
  });
  return rows;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Rows cut into pieces at episode boundaries, each formatted on its own: about 256 KB of text.
constexpr std::size_t kPieceRows = 2048;

/// A set's CSV text, made piece by piece: the header, then the rows in pieces of whole episodes,
/// formatted a batch of pieces at a time on several threads and handed to `sink` in order. The
/// batch's buffers are reused, so the text is never all in memory.
template <class Sink>
void format_in_pieces(const TrajectorySet& set, int threads, Sink sink) {
  std::string header = "episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius";
  header += set.has_group ? ",group\n" : "\n";
  sink(header);
  // What a trajectory repeats on each of its rows ("episode,agent," and ",goal_x,goal_y,
  // radius[,group]\n") is formatted once; so is t while consecutive rows share it.
  std::vector<std::string> head(set.trajectories.size()), tail(set.trajectories.size());
  for (std::size_t k = 0; k < set.trajectories.size(); ++k) {
    const AgentTrajectory& t = set.trajectories[k];
    append_int(head[k], t.episode);
    head[k] += ',';
    append_int(head[k], t.agent);
    head[k] += ',';
    for (double v : {t.goal.x, t.goal.y, t.radius}) {
      tail[k] += ',';
      append_number(tail[k], v);
    }
    if (set.has_group) {
      tail[k] += ',';
      append_int(tail[k], t.group);
    }
    tail[k] += '\n';
  }
  const std::vector<Row> rows = rows_in_order(set);
  std::vector<std::size_t> cuts{0};  // piece p holds rows [cuts[p], cuts[p + 1])
  for (std::size_t i = 1; i < rows.size(); ++i)
    if (i - cuts.back() >= kPieceRows && rows[i].tr->episode != rows[i - 1].tr->episode) cuts.push_back(i);
  cuts.push_back(rows.size());
  const auto format_piece = [&](std::size_t p, std::string& out) {
    out.clear();
    // Each row is put together in `line` and appended once: at most 24 + 12 + 24 + 4 x 25 + 89 bytes.
    char line[512];
    char t_text[32];
    std::size_t t_size = 0;
    double t_last = 0;
    for (std::size_t i = cuts[p]; i < cuts[p + 1]; ++i) {
      const Row& r = rows[i];
      const auto k = static_cast<std::size_t>(r.tr - set.trajectories.data());
      char* at = std::copy(head[k].begin(), head[k].end(), line);
      at = std::to_chars(at, line + sizeof line, r.p->step).ptr;
      *at++ = ',';
      if (t_size == 0 || !same_bits(r.p->t, t_last)) {
        t_size = static_cast<std::size_t>(std::to_chars(t_text, t_text + sizeof t_text, r.p->t).ptr - t_text);
        t_last = r.p->t;
      }
      at = std::copy(t_text, t_text + t_size, at);
      for (double v : {r.p->position.x, r.p->position.y, r.p->velocity.x, r.p->velocity.y}) {
        *at++ = ',';
        at = std::to_chars(at, line + sizeof line, v).ptr;  // shortest round-trip form
      }
      at = std::copy(tail[k].begin(), tail[k].end(), at);
      out.append(line, at);
    }
  };
  const std::size_t pieces = cuts.size() - 1;
  std::vector<std::string> batch(std::min<std::size_t>(pieces, 4 * static_cast<std::size_t>(std::max(1, threads))));
  for (std::size_t first = 0; first < pieces; first += batch.size()) {
    const std::size_t n = std::min(batch.size(), pieces - first);
    parallel_for(n, threads, [] { return 0; }, [&](int&, std::size_t j) { format_piece(first + j, batch[j]); });
    for (std::size_t j = 0; j < n; ++j) sink(batch[j]);
  }
}

}  // namespace

std::string format_trajectory_csv(const TrajectorySet& set, int threads) {
  std::string out;
  format_in_pieces(set, threads, [&](const std::string& piece) { out += piece; });
  return out;
}

void write_trajectory_csv(const std::string& path, const TrajectorySet& set, int threads) {
  AtomicFile f(path, true);
  format_in_pieces(set, threads, [&](const std::string& piece) {
    f.stream().write(piece.data(), static_cast<std::streamsize>(piece.size()));
  });
  f.commit();
}

}  // namespace cg
