// Stage 3 of `crowdgail reproduce`: the baselines and every model seed on the test cases
// (stages.h).
#include "learning/evaluate.h"
#include "learning/policy.h"
#include "sim/eval/baselines.h"
#include "sim/util/atomic_file.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// The stage's outputs parse and cover every test trajectory; fills `out`.
bool load_eval(const EvalFiles& f, std::size_t expected, SeedRun& out) {
  const auto j = read_json(f.json);
  if (!j || !j->contains("success_rate")) return false;
  const auto text = read_text(f.items);
  if (!text) return false;
  auto items = parse_items_csv(*text);
  if (!items || items->size() != expected) return false;
  if (!read_trajectories(f.rollout)) return false;
  out.items = std::move(*items);
  out.summary = summarize(out.items);
  return true;
}

void write_eval(const EvalFiles& f, const EvalReport& r) {
  fs::create_directories(fs::path(f.json).parent_path());
  write_trajectory_csv(f.rollout, r.rollouts);
  write_file_atomic(f.items, items_csv(r.items));
  write_file_atomic(f.json, eval_json(r).dump(2) + "\n");  // last: it marks the stage done
}

}  // namespace

EvalRequest on_test_cases(const Run& run) {
  EvalRequest r;
  r.scene_path = run.scene_path;
  r.scene = &run.scene;
  r.demos_path = run.test_csv;
  r.demos = &run.test;
  r.folder = run.dir / "eval";
  r.threads = run.opt.threads;
  return r;
}

EvalFiles eval_files(const fs::path& folder, const std::string& stem) {
  return {(folder / (stem + ".json")).string(), (folder / (stem + "_items.csv")).string(),
          (folder / (stem + "_rollout.csv")).string()};
}

std::string command(const EvalRequest& r) {
  const EvalFiles f = r.files();
  CommandLine c("crowdgail eval");
  if (r.learned) {
    // The CLI runs a crowdgail model jointly unless told --no-joint.
    c.opt("--model", r.model)
        .opt_int("--rollouts", kEvalRollouts)
        .opt_int("--seed", static_cast<long long>(kEvalSeed))
        .flag("--joint", r.joint)
        .flag("--no-joint", !r.joint && r.key == "crowdgail")
        .opt_int("--threads", r.threads);
  } else {
    c.opt("--baseline", r.baseline).flag("--joint", r.joint);
  }
  return c.opt("--scene", r.scene_path)
      .opt("--demos", r.demos_path)
      .opt("--json", f.json)
      .opt("--out", f.rollout)
      .str();
}

void evaluate(Run& run, std::map<std::string, MethodRuns>& into, const EvalRequest& r) {
  const EvalFiles f = r.files();
  run.commands.push_back(r.custom ? "# " + r.no_cli : command(r));
  MethodRuns& m = into[r.key];
  m.key = r.key;
  m.label = r.label;
  m.learned = r.learned;
  SeedRun sr;
  sr.seed = r.learned ? r.seed : 0;
  const std::string name = r.stage_prefix + "eval " + r.key + (r.learned ? " seed " + std::to_string(r.seed) : "");
  stage(
      run, name, [&] { return load_eval(f, r.demos->trajectories.size(), sr); },
      [&] {
        EvalReport report;
        if (r.custom) {
          report = r.custom();
        } else if (r.learned) {
          const learn::NavPolicy policy = learn::NavPolicy::load(r.model + "/model.ckpt");
          learn::PolicyEvalOptions o;
          o.joint = r.joint;
          o.rollouts = kEvalRollouts;
          o.seed = kEvalSeed;
          o.threads = r.threads;
          report = learn::evaluate_policy(*r.scene, *r.demos, r.demos_path, policy, o).report;
        } else {
          EvalOptions o;
          o.agent_defaults = eval_agent_defaults(*r.scene);
          o.joint = r.joint;
          report = evaluate_controller(*r.scene, *r.demos, r.demos_path, r.baseline, baseline_factory(r.baseline), o);
        }
        write_eval(f, report);
        sr.items = report.items;
        sr.summary = summarize(sr.items);
      });
  if (!run.stop()) m.runs.push_back(std::move(sr));
}

void evaluate_all(Run& run) {
  for (const std::string& b : baseline_names()) {
    EvalRequest r = on_test_cases(run);
    r.key = r.baseline = b;
    r.label = label_of_baseline(b);
    evaluate(run, run.methods, r);
    if (run.stop()) return;
  }
  for (const Variant& v : variants())
    for (int seed : run.training_seeds) {
      EvalRequest r = on_test_cases(run);
      r.key = v.algo;
      r.label = v.label;
      r.learned = true;
      r.seed = seed;
      r.model = model_dir(run, v.algo, seed);
      r.joint = learn::parse_algo(v.algo) == learn::Algo::CrowdGail;
      evaluate(run, run.methods, r);
      if (run.stop()) return;
    }
  // Figure 6's "without social awareness": MemoryGAIL (no neighbours in its observation)
  // run with every agent learned at once, as CrowdGAIL is.
  for (int seed : run.training_seeds) {
    EvalRequest r = on_test_cases(run);
    r.key = "memorygail_joint";
    r.label = "MemoryGAIL --joint";
    r.learned = true;
    r.seed = seed;
    r.model = model_dir(run, "memorygail", seed);
    r.joint = true;
    evaluate(run, run.methods, r);
    if (run.stop()) return;
  }
  // Walking straight in the same condition (every agent at once, nobody replayed): the
  // like-for-like reference for CrowdGAIL's joint ADE.
  EvalRequest r = on_test_cases(run);
  r.key = "straight_line_joint";
  r.label = "Straight line --joint";
  r.baseline = "straight_line";
  r.joint = true;
  evaluate(run, run.methods, r);
}

}  // namespace cg::reproduce
