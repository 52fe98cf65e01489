// The resumable stage machinery of `crowdgail reproduce` (state.h).
#include "tools/reproduce/state.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>

#include "learning/trainer.h"
#include "sim/util/atomic_file.h"

namespace cg::reproduce {

std::optional<json> read_json(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  std::ifstream in(p);
  json j = json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  return j;
}

std::optional<long long> int_field(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer()) return std::nullopt;
  return it->get<long long>();
}

std::optional<std::string> string_field(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_string()) return std::nullopt;
  return it->get<std::string>();
}

double number_field(const json& j, const char* key) {
  if (!j.is_object()) return std::nan("");
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : std::nan("");
}

std::optional<std::string> read_text(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  if (!in.good() && !in.eof()) return std::nullopt;
  return s.str();
}

std::optional<TrajectorySet> read_trajectories(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  try {
    return read_trajectory_csv(p.string());
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

bool png_ok(const fs::path& p, const std::vector<fs::path>& inputs) {
  const auto text = read_text(p);
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (!text || text->size() < 33 || text->compare(0, 8, std::string(reinterpret_cast<const char*>(sig), 8)) != 0 ||
      text->compare(12, 4, "IHDR") != 0)
    return false;
  std::error_code ec;
  const auto t = fs::last_write_time(p, ec);
  if (ec) return false;
  for (const auto& in : inputs) {
    const auto ti = fs::last_write_time(in, ec);
    if (ec || ti > t) return false;
  }
  return true;
}

void write_if_changed(const std::string& path, const std::string& content) {
  if (read_text(path) != content) write_file_atomic(path, content);
}

bool not_older(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  const auto ta = fs::last_write_time(a, ec);
  if (ec) return false;
  const auto tb = fs::last_write_time(b, ec);
  return ec || ta >= tb;
}

std::string fixed_cell(double v, int digits) {
  if (!std::isfinite(v)) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string csv_num(double v) {
  if (!std::isfinite(v)) return "";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string secs(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, s < 10 ? "%.2f s" : "%.1f s", s);
  return buf;
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
  return buf;
}

Timings::Timings(fs::path path) : path_(std::move(path)) {
  if (auto j = read_json(path_); j && j->contains("stages") && (*j)["stages"].is_object()) stages_ = (*j)["stages"];
  else stages_ = json::object();
}

void Timings::ran(const std::string& stage, double seconds) {
  stages_[stage] = {{"seconds", seconds}, {"at", now_utc()}};
  this_run_[stage] = "ran";
  write_file_atomic(path_.string(), json{{"stages", stages_}}.dump(2) + "\n");
}

double Timings::seconds(const std::string& stage) const {
  auto it = stages_.find(stage);
  if (it == stages_.end() || !it->is_object()) return std::nan("");
  return number_field(*it, "seconds");  // timings.json may have been edited: check the type
}

std::string Timings::status(const std::string& stage) const {
  auto it = this_run_.find(stage);
  return it == this_run_.end() ? "—" : it->second;
}

void Timings::note(const std::string& stage) {
  if (std::find(order_.begin(), order_.end(), stage) == order_.end()) order_.push_back(stage);
}

bool Run::stop() const { return learn::interrupt_flag().load(); }

}  // namespace cg::reproduce
