#include <deltatune/io/problem_io.hpp>
#include <deltatune/base/escape.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/base/text_file.hpp>
#include <deltatune/io/trajectory_csv.hpp>

#include <yaml-cpp/yaml.h>

#include "yaml_reader.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <set>
#include <sstream>
#include <unistd.h>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <sys/stat.h>
#include <utility>
#include <vector>

namespace deltatune {

namespace {
using io_detail::Reader;
using io_detail::load_yaml;

namespace fs = std::filesystem;

// A path written in a file, relative to that file's folder unless absolute.
std::string relative_to(const std::string& file, const std::string& written) {
  const fs::path wp(written);
  return wp.is_absolute() ? wp.lexically_normal().string()
                          : (fs::path(file).parent_path() / wp).lexically_normal().string();
}

// Upper limits of the robot's constants and the plant's mass keys (problems/README.md): far above any Delta robot
// (the largest carry tens of kg on arms of a metre or two, with gear ratios below 200), and low enough that the
// model's inertia I_b = motor_inertia gear_ratio^2 + ..., its masses and its gravity torques stay finite numbers
// (gear_ratio 1e308 makes I_b infinite; the simulator then reports nonsense at t = 0).
constexpr double kMaxRobotLength = 100.0;    // m
constexpr double kMaxRobotMass = 1e4;        // kg
constexpr double kMaxRobotInertia = 1e4;     // kg m^2
constexpr double kMaxGearRatio = 1e4;        // -
constexpr double kMaxGravity = 1e3;          // m/s^2 (100 g)
constexpr double kMaxPlantScale = 1e3;       // - (a plant's factor on a robot mass or inertia)

// v at most `max`: the key's line when this block writes it, else the block's (a value inherited from `from:`).
void check_at_most(const Reader& r, const YAML::Node& n, const char* key, const std::string& p, double v, double max,
                   const char* unit) {
  if (v <= max) return;
  r.fail(n[key].IsDefined() ? n[key] : n, Reader::join(p, key),
         fmt::format("{:g}{} is above the limit of {:g}{} (far above any Delta robot; keeps the model finite)", v, unit,
                     max, unit));
}

void check_robot_limits(const Reader& r, const YAML::Node& n, const DeltaParams& d) {
  const std::string p = "robot";
  for (const auto& [key, v] : {std::pair<const char*, double>{"base_radius", d.base_radius},
                               {"plate_radius", d.plate_radius},
                               {"upper_arm_length", d.upper_arm_length},
                               {"forearm_length", d.forearm_length}})
    check_at_most(r, n, key, p, v, kMaxRobotLength, " m");
  for (const auto& [key, v] : {std::pair<const char*, double>{"plate_mass", d.plate_mass},
                               {"upper_arm_mass", d.upper_arm_mass},
                               {"forearm_mass", d.forearm_mass},
                               {"elbow_mass", d.elbow_mass},
                               {"payload", d.payload}})
    check_at_most(r, n, key, p, v, kMaxRobotMass, " kg");
  if (d.upper_arm_inertia)
    check_at_most(r, n, "upper_arm_inertia", p, *d.upper_arm_inertia, kMaxRobotInertia, " kg m^2");
  check_at_most(r, n, "motor_inertia", p, d.motor_inertia, kMaxRobotInertia, " kg m^2");
  check_at_most(r, n, "gear_ratio", p, d.gear_ratio, kMaxGearRatio, "");
  check_at_most(r, n, "gravity", p, d.gravity, kMaxGravity, " m/s^2");
}

// The keys of `robot:` over `base` (a robot included with `from:`), or all required ones without a base.
DeltaParams read_robot_keys(const Reader& r, const YAML::Node& n, const std::optional<DeltaParams>& base) {
  const std::string p = "robot";
  r.check_keys(n, p,
               {"from", "base_radius", "plate_radius", "upper_arm_length", "forearm_length", "plate_mass",
                "upper_arm_mass", "forearm_mass", "elbow_mass", "forearm_split", "upper_arm_inertia", "motor_inertia",
                "gear_ratio", "payload", "gravity", "joint_names"});
  // Without a base every geometric and mass key is required; with one, a key not written keeps the base's value.
  auto def = [&](double DeltaParams::*field) -> std::optional<double> {
    if (base) return (*base).*field;
    return std::nullopt;
  };
  DeltaParams d = base.value_or(DeltaParams{});
  d.base_radius = r.positive(n, "base_radius", p, def(&DeltaParams::base_radius), "a length [m]");
  d.plate_radius = r.non_negative(n, "plate_radius", p, def(&DeltaParams::plate_radius), "a length [m]");
  d.upper_arm_length = r.positive(n, "upper_arm_length", p, def(&DeltaParams::upper_arm_length), "a length [m]");
  d.forearm_length = r.positive(n, "forearm_length", p, def(&DeltaParams::forearm_length), "a length [m]");
  d.plate_mass = r.positive(n, "plate_mass", p, def(&DeltaParams::plate_mass), "a mass [kg]");
  d.upper_arm_mass = r.positive(n, "upper_arm_mass", p, def(&DeltaParams::upper_arm_mass), "a mass [kg]");
  d.forearm_mass = r.non_negative(n, "forearm_mass", p, def(&DeltaParams::forearm_mass), "a mass [kg]");
  d.elbow_mass = r.non_negative(n, "elbow_mass", p, def(&DeltaParams::elbow_mass), "a mass [kg]");
  d.forearm_split = r.num(n, "forearm_split", p, base ? base->forearm_split : 2.0 / 3.0);
  if (n["upper_arm_inertia"].IsDefined())
    d.upper_arm_inertia = r.non_negative(n, "upper_arm_inertia", p, std::nullopt, "an inertia [kg m^2]");
  d.motor_inertia = r.non_negative(n, "motor_inertia", p, def(&DeltaParams::motor_inertia), "an inertia [kg m^2]");
  d.gear_ratio = r.positive(n, "gear_ratio", p, def(&DeltaParams::gear_ratio), "a ratio");
  d.payload = r.non_negative(n, "payload", p, base ? base->payload : 0.0, "a mass [kg]");
  d.gravity = r.non_negative(n, "gravity", p, base ? base->gravity : 9.81, "an acceleration [m/s^2]");
  check_robot_limits(r, n, d);
  std::string err;
  if (!d.is_valid(&err)) r.fail(n, "robot", err);
  return d;
}

// `robot.joint_names`: the three joints' names on the robot's controller (export --format ros2), or `base`'s.
std::vector<std::string> read_joint_names(const Reader& r, const YAML::Node& n, std::vector<std::string> base) {
  const YAML::Node j = n["joint_names"];
  if (!j.IsDefined()) return base;
  if (!j.IsSequence() || j.size() != 3) r.fail(j, "robot.joint_names", "expected a list of 3 names, joint 1 first");
  std::vector<std::string> names;
  for (const YAML::Node& e : j) {
    if (!e.IsScalar() || e.Scalar().empty()) r.fail(e, "robot.joint_names", "expected a non-empty name");
    names.push_back(e.Scalar());
  }
  return names;
}

struct RobotBlock {
  DeltaParams params;
  std::vector<std::string> joint_names;  ///< empty when not given
};

// `robot:`, following `from: FILE` (the robot block of another problem file, relative to this file's folder) and
// applying this block's keys over it. `chain` holds the files being read, outermost first: a cycle is refused.
RobotBlock read_robot(const Reader& r, const YAML::Node& n, std::vector<std::string>& chain) {
  r.require_map(n, "robot");
  std::optional<RobotBlock> base;
  if (const YAML::Node from = n["from"]; from.IsDefined()) {
    const std::string written = r.str(n, "from", "robot", std::nullopt);
    const std::string target = relative_to(r.file(), written);
    std::error_code ec;
    if (fs::is_directory(target, ec))
      r.fail(from, "robot.from", fmt::format("{} is a folder: expected a problem file", target));
    if (const std::string kind = special_file_kind(target); !kind.empty())
      r.fail(from, "robot.from", fmt::format("{} is {}, not a regular file: expected a problem file", target, kind));
    if (!fs::is_regular_file(target, ec))
      r.fail(from, "robot.from", fmt::format("no file at {} (paths are relative to this file's folder)", target));
    const std::string canonical = fs::weakly_canonical(target, ec).string();
    for (const std::string& c : chain)
      if (c == canonical) {
        std::string loop;
        for (const std::string& f : chain) loop += f + " -> ";
        r.fail(from, "robot.from", fmt::format("include cycle: {}{}", loop, canonical));
      }
    if (chain.size() >= 16) r.fail(from, "robot.from", "more than 16 nested robot includes");
    const YAML::Node other = load_yaml(target);
    const Reader ro(target);
    chain.push_back(canonical);
    base = read_robot(ro, ro.child(other, "robot", "", true), chain);
    chain.pop_back();
  }
  RobotBlock b;
  b.params = read_robot_keys(r, n, base ? std::optional<DeltaParams>(base->params) : std::nullopt);
  b.joint_names = read_joint_names(r, n, base ? base->joint_names : std::vector<std::string>{});
  return b;
}

// Reads plant keys over `base` (scenarios override only what they name).
PlantSpec read_plant(const Reader& r, const YAML::Node& n, const std::string& p, PlantSpec base) {
  r.check_keys(n, p,
               {"payload", "plate_mass_scale", "arm_mass_scale", "forearm_mass_scale", "motor_inertia_scale", "viscous",
                "coulomb", "coulomb_velocity", "disturbance", "torque_limit", "encoder_counts", "delay_steps",
                "delay_kind", "initial_error"});
  PlantSpec s = base;
  s.payload = r.non_negative(n, "payload", p, base.payload, "a mass [kg]");
  s.plate_mass_scale = r.positive(n, "plate_mass_scale", p, base.plate_mass_scale, "a factor");
  s.arm_mass_scale = r.positive(n, "arm_mass_scale", p, base.arm_mass_scale, "a factor");
  s.forearm_mass_scale = r.positive(n, "forearm_mass_scale", p, base.forearm_mass_scale, "a factor");
  s.motor_inertia_scale = r.positive(n, "motor_inertia_scale", p, base.motor_inertia_scale, "a factor");
  s.viscous = r.vec3(n, "viscous", p, base.viscous, true);
  s.coulomb = r.vec3(n, "coulomb", p, base.coulomb, true);
  s.coulomb_velocity = r.positive(n, "coulomb_velocity", p, base.coulomb_velocity, "a speed [rad/s]");
  s.loop.torque_limit = r.positive(n, "torque_limit", p, base.loop.torque_limit, "a torque [N m]");
  check_at_most(r, n, "payload", p, s.payload, kMaxRobotMass, " kg");
  for (const auto& [key, v] : {std::pair<const char*, double>{"plate_mass_scale", s.plate_mass_scale},
                               {"arm_mass_scale", s.arm_mass_scale}, {"forearm_mass_scale", s.forearm_mass_scale},
                               {"motor_inertia_scale", s.motor_inertia_scale}})
    check_at_most(r, n, key, p, v, kMaxPlantScale, "");
  // Ranges here only keep the casts exact; validate_plant below checks the domain (delay_steps 0..kMaxDelaySteps).
  s.loop.encoder_counts = r.int_in(n, "encoder_counts", p, base.loop.encoder_counts, 0);
  s.loop.delay_steps = r.int_in(n, "delay_steps", p, base.loop.delay_steps, 0);
  s.initial_error = r.vec3(n, "initial_error", p, base.initial_error, true);
  if (n["delay_kind"].IsDefined()) {
    const std::string kind = r.str(n, "delay_kind", p, std::nullopt);
    try {
      s.loop.delay_kind = parse_delay_kind(kind);
    } catch (const std::invalid_argument& e) {
      r.fail(n["delay_kind"], p + ".delay_kind", e.what());
    }
  }
  if (YAML::Node d = n["disturbance"]; d.IsDefined()) {
    const std::string dp = p + ".disturbance";
    r.check_keys(d, dp, {"kind", "amplitude", "start", "frequency", "phase", "bandwidth", "seed"});
    const std::string kind = r.str(d, "kind", dp, std::nullopt);
    try {
      s.disturbance.kind = parse_disturbance_kind(kind);
    } catch (const std::invalid_argument& e) {
      r.fail(d["kind"], dp + ".kind", e.what());
    }
    s.disturbance.amplitude = r.vec3(d, "amplitude", dp, base.disturbance.amplitude, true);
    s.disturbance.start = r.non_negative(d, "start", dp, base.disturbance.start, "a time [s]");
    s.disturbance.frequency = r.positive(d, "frequency", dp, base.disturbance.frequency, "a frequency [Hz]");
    s.disturbance.phase = r.num(d, "phase", dp, base.disturbance.phase);
    s.disturbance.bandwidth = r.positive(d, "bandwidth", dp, base.disturbance.bandwidth, "a frequency [Hz]");
    s.disturbance.seed = static_cast<std::uint64_t>(r.integer(
        d, "seed", dp, static_cast<std::int64_t>(base.disturbance.seed), 0, std::numeric_limits<std::int64_t>::max()));
  }
  try {
    validate_plant(s, p);
  } catch (const std::invalid_argument& e) {
    r.fail(n, p, e.what());
  }
  return s;
}

bool read_bool(const Reader& r, const YAML::Node& n, const char* key, const std::string& p, bool def) {
  const YAML::Node c = n[key];
  if (!c.IsDefined()) return def;
  try {
    return c.as<bool>();
  } catch (const YAML::Exception&) {
    r.fail(c, p + "." + key, "expected true or false");
  }
}

// `trajectory: {file: F, space: cartesian | joint}`: the samples of a planner, F relative to the problem's folder.
TrajectorySpec read_tabulated_trajectory(const Reader& r, const YAML::Node& n) {
  const std::string p = "trajectory";
  r.check_keys(n, p, {"file", "space", "hold_start", "hold_end", "max_condition", "torque_check"});
  TrajectorySpec t;
  const std::string file = relative_to(r.file(), r.str(n, "file", p, std::nullopt));
  const std::string space = r.str(n, "space", p, std::string("cartesian"));
  if (space != "cartesian" && space != "joint")
    r.fail(n["space"], p + ".space", fmt::format("unknown space '{}': expected cartesian or joint", space));
  std::error_code ec;
  if (!std::filesystem::exists(file, ec))
    r.fail(n["file"], p + ".file", fmt::format("no file at {} (paths are relative to this file's folder)", file));
  t.table = read_trajectory_csv(file, space);
  t.start = t.table->p.front();  // the first sample (joint angles for a joint-space table; unused then)
  // The samples are the motion: rests before and after are off unless asked for.
  t.hold_start = r.non_negative(n, "hold_start", p, 0.0, "a time [s]");
  t.hold_end = r.non_negative(n, "hold_end", p, 0.0, "a time [s]");
  t.max_condition = r.positive(n, "max_condition", p, 10.0, "a condition number");
  t.torque_check = read_bool(r, n, "torque_check", p, true);
  return t;
}

TrajectorySpec read_trajectory(const Reader& r, const YAML::Node& n) {
  const std::string p = "trajectory";
  r.require_map(n, p);
  if (n["file"].IsDefined()) return read_tabulated_trajectory(r, n);
  r.check_keys(n, p,
               {"start", "segments", "v_max", "a_max", "profile", "hold_start", "hold_end", "max_condition",
                "blend_radius", "torque_check"});
  TrajectorySpec t;
  t.start = r.vec3(n, "start", p, std::nullopt, false);
  t.blend_radius = r.non_negative(n, "blend_radius", p, 0.0, "a length [m]");
  t.v_max = r.positive(n, "v_max", p, std::nullopt, "a speed [m/s]");
  t.a_max = r.positive(n, "a_max", p, std::nullopt, "an acceleration [m/s^2]");
  const std::string prof = r.str(n, "profile", p, std::string("parabolic"));
  if (prof == "parabolic") t.profile = TimeProfile::parabolic;
  else if (prof == "trapezoidal") t.profile = TimeProfile::trapezoidal;
  else
    r.fail(n["profile"], p + ".profile", fmt::format("unknown profile '{}': expected parabolic or trapezoidal", prof));
  t.hold_start = r.non_negative(n, "hold_start", p, 0.0, "a time [s]");
  t.hold_end = r.non_negative(n, "hold_end", p, 0.2, "a time [s]");
  t.max_condition = r.positive(n, "max_condition", p, 10.0, "a condition number");
  t.torque_check = read_bool(r, n, "torque_check", p, true);
  YAML::Node segs = r.child(n, "segments", p, true);
  if (!segs.IsSequence()) r.fail(segs, p + ".segments", "expected a list of segments");
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const YAML::Node s = segs[i];
    const std::string sp = fmt::format("{}.segments[{}]", p, i);
    r.check_keys(s, sp, {"type", "to", "height", "bulge", "dwell"});
    SegmentSpec sg;
    const std::string type = r.str(s, "type", sp, std::nullopt);
    if (type == "line") sg.type = SegmentType::line;
    else if (type == "semi_ellipse") sg.type = SegmentType::semi_ellipse;
    else r.fail(s["type"], sp + ".type", fmt::format("unknown segment type '{}': expected line or semi_ellipse", type));
    sg.to = r.vec3(s, "to", sp, std::nullopt, false);
    if (sg.type == SegmentType::semi_ellipse) {
      sg.height = r.positive(s, "height", sp, std::nullopt, "a length [m]");
      sg.bulge = r.vec3(s, "bulge", sp, Vec3(0, 0, 1), false);
    } else if (s["height"].IsDefined() || s["bulge"].IsDefined()) {
      r.fail(s, sp, "height and bulge apply only to type semi_ellipse");
    }
    sg.dwell = r.non_negative(s, "dwell", sp, 0.0, "a time [s]");
    t.segments.push_back(sg);
  }
  return t;
}

PaperResults read_paper_results(const Reader& r, const YAML::Node& n) {
  const std::string p = "paper_results";
  r.check_keys(n, p, {"source", "npd", "pdsmc", "npdsmc", "pd"});
  PaperResults pr;
  pr.source = r.str(n, "source", p, std::nullopt);
  for (const auto& kv : n) {
    const std::string law = kv.first.as<std::string>();
    if (law == "source") continue;
    const std::string lp = p + "." + law;
    const YAML::Node l = kv.second;
    r.check_keys(l, lp, {"rmse", "rmse_x", "rmse_y", "rmse_z"});
    PaperResult res;
    res.rmse = r.positive(l, "rmse", lp, std::nullopt, "an RMSE [m]");
    if (l["rmse_x"].IsDefined()) res.rmse_x = r.positive(l, "rmse_x", lp, std::nullopt, "an RMSE [m]");
    if (l["rmse_y"].IsDefined()) res.rmse_y = r.positive(l, "rmse_y", lp, std::nullopt, "an RMSE [m]");
    if (l["rmse_z"].IsDefined()) res.rmse_z = r.positive(l, "rmse_z", lp, std::nullopt, "an RMSE [m]");
    pr.laws.emplace_back(parse_controller(law), res);
  }
  return pr;
}

}  // namespace

Problem load_problem(const std::string& path) {
  const YAML::Node root = load_yaml(path);
  const Reader r(path);
  r.check_keys(root, "",
               {"name", "description", "robot", "control", "simulation", "plant", "trajectory", "scenarios", "region",
                "paper_results", "uncertainty", "spec", "monte_carlo"});
  Problem pb;
  pb.path = path;
  pb.name = r.str(root, "name", "", std::nullopt);
  std::error_code ec;
  std::vector<std::string> chain{fs::weakly_canonical(path, ec).string()};
  RobotBlock robot = read_robot(r, r.child(root, "robot", "", true), chain);
  pb.robot = robot.params;
  pb.joint_names = std::move(robot.joint_names);

  if (YAML::Node c = root["control"]; c.IsDefined()) {
    r.check_keys(c, "control", {"period", "substeps", "integrator"});
    pb.plant.loop.period = r.positive(c, "period", "control", 1e-3, "a period [s]");
    pb.sim.substeps = r.int_in(c, "substeps", "control", pb.sim.substeps, 1, 1000);
    const std::string integ = r.str(c, "integrator", "control", std::string(to_string(pb.sim.integrator)));
    try {
      pb.sim.integrator = parse_integrator(integ);
    } catch (const std::invalid_argument& e) {
      r.fail(c["integrator"], "control.integrator", e.what());
    }
  }
  if (YAML::Node s = root["simulation"]; s.IsDefined()) {
    r.check_keys(s, "simulation", {"max_joint_speed", "max_tracking_error"});
    pb.sim.max_joint_speed = r.positive(s, "max_joint_speed", "simulation", pb.sim.max_joint_speed, "a speed [rad/s]");
    pb.sim.max_tracking_error =
        r.positive(s, "max_tracking_error", "simulation", pb.sim.max_tracking_error, "an angle [rad]");
  }
  // The base plant starts from the defaults with the control period read above; every scenario, uncertainty draw
  // and Monte Carlo draw copies the base plant, so the period has this one owner.
  if (YAML::Node pl = root["plant"]; pl.IsDefined()) pb.plant = read_plant(r, pl, "plant", pb.plant);

  pb.trajectory = read_trajectory(r, r.child(root, "trajectory", "", true));

  if (YAML::Node sc = root["scenarios"]; sc.IsDefined()) {
    if (!sc.IsSequence() || sc.size() == 0) r.fail(sc, "scenarios", "expected a non-empty list of scenarios");
    std::set<std::string> seen;
    for (std::size_t i = 0; i < sc.size(); ++i) {
      const std::string sp = fmt::format("scenarios[{}]", i);
      r.check_keys(sc[i], sp, {"name", "plant"});
      Scenario s;
      s.name = r.str(sc[i], "name", sp, std::nullopt);
      if (!seen.insert(s.name).second)
        r.fail(sc[i]["name"], sp + ".name", fmt::format("duplicate scenario name '{}'", s.name));
      s.plant = sc[i]["plant"].IsDefined() ? read_plant(r, sc[i]["plant"], sp + ".plant", pb.plant) : pb.plant;
      pb.scenarios.push_back(s);
    }
  } else {
    pb.scenarios.push_back(Scenario{"nominal", pb.plant});
  }

  if (YAML::Node mc = root["monte_carlo"]; mc.IsDefined()) {
    pb.monte_carlo = io_detail::read_monte_carlo(r, mc);
    // Named scenarios first (the first stays the nominal one), then the sampled plants; a name clash is an error.
    std::set<std::string> names;
    for (const Scenario& s : pb.scenarios) names.insert(s.name);
    for (Scenario& s : pb.monte_carlo.scenarios(pb.plant)) {
      if (names.count(s.name))
        r.fail(mc, "monte_carlo",
               fmt::format("the sampled scenario name '{}' is already a scenario's: rename that one", s.name));
      pb.scenarios.push_back(std::move(s));
    }
  }

  if (YAML::Node rg = root["region"]; rg.IsDefined()) {
    r.check_keys(rg, "region", {"box"});
    if (YAML::Node b = rg["box"]; b.IsDefined()) {
      r.check_keys(b, "region.box", {"lo", "hi"});
      JointBox box;
      box.lo = r.vec3(b, "lo", "region.box", std::nullopt, true);
      box.hi = r.vec3(b, "hi", "region.box", std::nullopt, true);
      for (int i = 0; i < 3; ++i)
        if (!(box.lo[i] < box.hi[i])) r.fail(b, "region.box", fmt::format("expected lo < hi for joint {}", i + 1));
      pb.joint_box = box;
    }
  }

  if (YAML::Node pr = root["paper_results"]; pr.IsDefined()) pb.paper_results = read_paper_results(r, pr);
  if (YAML::Node u = root["uncertainty"]; u.IsDefined()) pb.uncertainty = io_detail::read_uncertainty(r, u);
  if (YAML::Node sp = root["spec"]; sp.IsDefined()) pb.spec = io_detail::read_spec(r, sp);
  return pb;
}

Feedforward io_detail::read_feedforward_keys(const Reader& r, const YAML::Node& root, const std::string& path) {
  Feedforward ff;
  try {
    ff.kind = parse_feedforward_kind(r.str(root, "feedforward", "", std::string("none")));
  } catch (const std::invalid_argument& e) {
    r.fail(root["feedforward"], "feedforward", e.what());
  }
  const std::string model = r.str(root, "feedforward_model", "", std::string("nominal"));
  if (model.empty())
    r.fail(root["feedforward_model"], "feedforward_model",
           "expected nominal or the path of a bounds file from `fit --out`");
  if (model != "nominal") {
    const std::string resolved = relative_to(path, model);
    std::error_code ec;
    if (!fs::is_regular_file(resolved, ec))
      r.fail(root["feedforward_model"], "feedforward_model",
             fmt::format("no bounds file at {} (expected nominal or a path relative to this file's folder)", resolved));
    try {
      ff.model = load_feedforward_model(resolved);
    } catch (const InputError& e) {
      r.fail(root["feedforward_model"], "feedforward_model",
             fmt::format("cannot use {} as the model: {}", resolved, e.what()));
    }
    ff.source = resolved;
  }
  return ff;
}

GainsFile load_gains(const std::string& path, double gear_ratio) {
  const YAML::Node root = load_yaml(path);
  const Reader r(path);
  r.check_keys(root, "", {"controller", "note", "units", "gains", "switching", "boundary_layer", "feedforward",
                          "feedforward_model"});
  GainsFile gf;
  gf.path = path;
  if (root["controller"].IsDefined()) {
    try {
      gf.controller = parse_controller(r.str(root, "controller", "", std::nullopt));
    } catch (const std::invalid_argument& e) {
      r.fail(root["controller"], "controller", e.what());
    }
  }
  gf.note = r.str(root, "note", "", std::string());
  std::string pos = "joint_rad", trq = "joint_Nm", vel;  // vel empty: the position unit per second
  const YAML::Node u = root["units"];
  if (u.IsDefined()) {
    r.check_keys(u, "units", {"position", "velocity", "torque"});
    pos = r.str(u, "position", "units", std::nullopt);
    trq = r.str(u, "torque", "units", std::nullopt);
    vel = r.str(u, "velocity", "units", std::string());
  }
  try {
    gf.units = GainUnits::from_names(pos, trq, gear_ratio, vel);
  } catch (const std::invalid_argument& e) {
    // from_names names the key ("units.velocity: ..."): report it at that key's line.
    const std::string msg = e.what();
    for (const char* k : {"position", "velocity", "torque"}) {
      const std::string key = std::string("units.") + k;
      if (msg.rfind(key + ": ", 0) == 0)
        r.fail(u.IsDefined() && u[k].IsDefined() ? u[k] : u, key, msg.substr(key.size() + 2));
    }
    r.fail(u, "units", msg);
  }
  const YAML::Node g = r.child(root, "gains", "", true);
  r.check_keys(g, "gains",
               {"K_p0", "K_d0", "K_pmin", "K_pmax", "K_dmin", "K_dmax", "lambda", "alpha_1", "alpha_2", "delta_1",
                "delta_2", "H"});
  for (int i = 0; i < 12; ++i) gain_ref(gf.user, i) = r.num(g, kGainNames[i], "gains", std::nullopt);
  const std::string sw = r.str(root, "switching", "", std::string("sgn"));
  try {
    gf.user.switching = parse_switching(sw);
  } catch (const std::invalid_argument& e) {
    r.fail(root["switching"], "switching", e.what());
  }
  gf.user.phi = r.num(root, "boundary_layer", "", 0.0);
  std::string err;
  if (!gf.user.is_valid(&err)) {
    const std::string key = err.substr(0, err.find(' '));
    const YAML::Node at = g[key].IsDefined() ? g[key] : (root[key].IsDefined() ? root[key] : g);
    r.fail(at, key == "boundary_layer" ? key : "gains." + key, err);
  }
  if (gf.controller && (*gf.controller == ControllerType::pd || *gf.controller == ControllerType::pdsmc) &&
      (gf.user.alpha_1 != 1.0 || gf.user.alpha_2 != 1.0))
    r.fail(g, "gains.alpha_1",
           fmt::format("controller {} uses K_p0, K_d0 as fixed linear gains: alpha_1 and alpha_2 must be 1",
                       to_string(*gf.controller)));
  gf.si = to_si(gf.user, gf.units);

  gf.feedforward = io_detail::read_feedforward_keys(r, root, path);
  return gf;
}

GainsFile load_gains_for(const std::string& path, double gear_ratio, ControllerType type) {
  GainsFile gf = load_gains(path, gear_ratio);
  const bool fixed = type == ControllerType::pd || type == ControllerType::pdsmc;
  if (fixed && (gf.user.alpha_1 != 1.0 || gf.user.alpha_2 != 1.0))
    throw InputError(
        fmt::format("{}: gains.alpha_1/alpha_2: controller {} uses K_p0 and K_d0 as fixed linear gains, so the "
                    "file must have alpha_1 = alpha_2 = 1 (it has {} and {})",
                    path, to_string(type), gf.user.alpha_1, gf.user.alpha_2));
  return gf;
}

std::vector<GainsReading> paper_gains_readings(double gear_ratio,
                                               const std::function<std::string(const std::string&)>& resolve) {
  struct Reading {
    const char* name;
    const char* files;   // where the gains come from
    const char* suffix;  // configs/paper-LAW{suffix}.yaml
    bool numbers_as_si;  // the file's user numbers as SI joint side
  };
  static constexpr Reading kReadings[] = {
      {"all joint degrees", "configs/paper-*-degrees.yaml", "-degrees", false},
      {"proportional per degree, derivative per rad/s", "configs/paper-*.yaml", "", false},
      {"all SI", "configs/paper-*.yaml numbers as joint_rad, joint_rad_s, joint_Nm", "", true},
  };
  std::vector<GainsReading> out;
  for (const Reading& rd : kReadings) {
    GainsReading r{rd.name, rd.files, {}};
    for (ControllerType t : kPaperLaws) {
      GainsFile gf =
          load_gains_for(resolve(fmt::format("configs/paper-{}{}.yaml", to_string(t), rd.suffix)), gear_ratio, t);
      if (rd.numbers_as_si) {
        gf.units = GainUnits{};  // joint_rad, joint_rad_s, joint_Nm: every scale 1
        gf.si = to_si(gf.user, gf.units);
      }
      r.sets.emplace_back(t, std::move(gf));
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::string gains_to_yaml(const Gains& g, std::optional<ControllerType> controller, const std::string& note,
                          const Feedforward& ff, const std::string& out_path) {
  std::string s;
  if (controller) s += fmt::format("controller: {}\n", to_string(*controller));
  if (!note.empty()) s += fmt::format("note: {}\n", yaml_quoted(note));
  s += "units:\n  position: joint_rad     # errors in joint-side rad\n  velocity: joint_rad_s   # velocity errors in "
       "joint-side "
       "rad/s\n  torque: joint_Nm        # joint-side N m\n";
  s += "gains:\n";
  for (int i = 0; i < 12; ++i)
    s += fmt::format("  {}: {:.17g}   # {}\n", kGainNames[i], gain_value(g, i), kGainUnits[i]);
  s += fmt::format("switching: {}\n", to_string(g.switching));
  s += fmt::format("boundary_layer: {:.17g}   # phi [rad/s]\n", g.phi);
  if (ff.enabled()) {
    s += fmt::format("feedforward: {}   # tau = tau_ff + (10), saturated as a sum\n", to_string(ff.kind));
    std::string model = "nominal";
    if (ff.model) {
      namespace fs = std::filesystem;
      model = ff.source;
      if (!out_path.empty()) {
        std::error_code ec;
        const fs::path base = fs::absolute(fs::path(out_path), ec).parent_path();
        const fs::path rel = fs::absolute(fs::path(ff.source), ec).lexically_relative(base);
        if (!ec && !rel.empty()) model = rel.string();
      }
    }
    s += fmt::format("feedforward_model: {}   # nominal, or a bounds file from `fit --out` (relative to this file)\n",
                     yaml_quoted(model));
  }
  return s;
}

std::string trace_to_csv(const Trace& tr) {
  const bool ff = !tr.tau_ff.empty();  // feedforward runs add its part of tau as the last three columns
  std::string s =
      std::string("t,xd,yd,zd,x,y,z,q1,q2,q3,qd1,qd2,qd3,dqd1,dqd2,dqd3,dq1,dq2,dq3,tau1,tau2,tau3,d1,d2,d3,s1,s2,s3") +
      (ff ? ",tauff1,tauff2,tauff3\n" : "\n");
  s.reserve(tr.t.size() * 400);
  auto v3 = [&](const Vec3& v) { s += fmt::format(",{:.9g},{:.9g},{:.9g}", v[0], v[1], v[2]); };
  for (std::size_t k = 0; k < tr.t.size(); ++k) {
    s += fmt::format("{:.6f}", tr.t[k]);
    v3(tr.x_d[k]);
    v3(tr.x[k]);
    v3(tr.q[k]);
    v3(tr.q_d[k]);
    v3(tr.qdot_d[k]);
    v3(tr.qdot[k]);
    v3(tr.tau[k]);
    v3(tr.d[k]);
    v3(tr.s[k]);
    if (ff) v3(tr.tau_ff[k]);
    s += '\n';
  }
  return s;
}

}  // namespace deltatune
