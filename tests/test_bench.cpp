// The bench module's measuring code and the JSON documents of its figures (bench/bench.hpp, io/json_io.hpp).
#include <deltatune/bench/bench.hpp>
#include <deltatune/io/json_io.hpp>

#include <catch2/catch.hpp>

using namespace deltatune;

TEST_CASE("bench: worst_rmse_difference is the largest relative RMSE difference of the four", "[bench]") {
  SimResult a, ref;
  ref.metrics.rmse_x = 1.0, ref.metrics.rmse_y = 2.0, ref.metrics.rmse_z = 4.0, ref.metrics.rmse = 8.0;
  a.metrics.rmse_x = 1.1, a.metrics.rmse_y = 1.0, a.metrics.rmse_z = 4.4, a.metrics.rmse = 8.0;
  CHECK(worst_rmse_difference(a, ref) == Approx(0.5));  // |1 - 2| / 2 on y beats 0.1 on x and z
  CHECK(worst_rmse_difference(ref, ref) == 0.0);
}

TEST_CASE("bench: the tune bench's JSON keys each run and its speed-ups from evaluations per wall second", "[bench]") {
  TuneBenchResult r{"p", 6, "AVX2", 4, {}};
  r.runs = {{1, 1, 100, 10.0}, {1, 0, 100, 5.0}, {2, 1, 100, 4.0}, {2, 0, 100, 2.0}};  // 10, 20, 25, 50 evals/s
  r.same_result = true, r.feasible = true, r.best_cost_m = 1e-4;
  const Json j = bench_tune_json(r);
  std::vector<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  const std::vector<std::string> expected = {
      "problem", "batch_target", "batch_lanes", "evaluations_scalar_1", "wall_s_scalar_1", "evals_per_s_scalar_1",
      "evaluations_batched_1", "wall_s_batched_1", "evals_per_s_batched_1", "evaluations_scalar_2", "wall_s_scalar_2",
      "evals_per_s_scalar_2", "evaluations_batched_2", "wall_s_batched_2", "evals_per_s_batched_2",
      "speedup_batched_1_thread", "speedup_batched_2_threads", "speedup_2_threads_scalar", "speedup_2_threads_batched",
      "same_result", "feasible", "best_cost_m"};
  CHECK(keys == expected);
  CHECK(j["evals_per_s_batched_2"].get<double>() == Approx(50.0));
  CHECK(j["speedup_batched_1_thread"].get<double>() == Approx(2.0));
  CHECK(j["speedup_batched_2_threads"].get<double>() == Approx(2.0));
  CHECK(j["speedup_2_threads_scalar"].get<double>() == Approx(2.5));
  CHECK(j["speedup_2_threads_batched"].get<double>() == Approx(2.5));
}

TEST_CASE("bench: the integrators' and scale benches' JSON state costs and speed-ups against the first row",
          "[bench]") {
  IntegratorBenchResult ir{"p", 1e-3, {"nominal", "heavy"}, {}};
  ir.rows = {{Integrator::verlet, 0.2, {1e-3, 2e-3}}, {Integrator::rk4, 0.5, {1e-5, 3e-5}}};
  const Json j = bench_integrators_json(ir);
  REQUIRE(j["integrators"].size() == 2);
  CHECK(j["integrators"][1]["integrator"] == "rk4");
  CHECK(j["integrators"][1]["cost_vs_verlet"].get<double>() == Approx(2.5));
  CHECK(j["integrators"][1]["worst_rmse_rel_error"]["heavy"].get<double>() == 3e-5);
  ScaleBenchResult sr{"mc", 1001, 150, true, {{1, 1, 150, 30.0, 5.0}, {2, 1, 150, 20.0, 7.5}}};
  const Json s = bench_scale_json(sr);
  CHECK(s["runs"][1]["speedup"].get<double>() == Approx(1.5));
  CHECK(s["runs"][0]["speedup"].get<double>() == 1.0);
}
