#pragma once
// Counterexample-guided tuning (tune --falsify-rounds): tune (run_tune_job); falsify the result over the problem's
// uncertainty set (falsify/falsifier.hpp); add the worst case to the problem's scenarios and tune again from the
// last gains, with the counterexamples joining the tuned scenarios. The rounds stop when falsify finds no
// counterexample, after TuneRoundsOptions::rounds rounds, on a stop, when a round finds no feasible gain set, or
// when a round would only repeat the last (its worst case is already a scenario, or the re-tune returned the same
// gains: FalsifyRound::note says which).

#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/tune/tune_job.hpp>

#include <functional>
#include <string>
#include <vector>

namespace deltatune {

/// The most counterexample-guided rounds (--falsify-rounds): each is a whole tune.
inline constexpr int kMaxFalsifyRounds = 20;

/// One round of counterexample-guided tuning: tune, then falsify the result.
struct FalsifyRound {
  int round = 0;
  double nominal_rmse = 0;        ///< [m] the tuned gains on the first tuned scenario
  long tune_evaluations = 0;
  bool feasible = false;          ///< the tune found a feasible set (else the round ends the loop unfalsified)
  bool falsified_run = false;     ///< falsify ran on the round's gains (not after an infeasible or stopped tune)
  bool counterexample = false;    ///< falsify found a counterexample (worst_rho < 0)
  long falsify_evaluations = 0;
  double worst_rho = 0;           ///< falsify's lowest rho on the round's gains
  std::string binding;            ///< its clause
  std::string added;              ///< the scenario added for the next round; empty when none
  std::string point;              ///< the worst point, dimension by dimension
  std::string note;               ///< why the rounds stopped with a counterexample left, when they did
};

struct TuneRoundsOptions {
  TuneJobOptions tune;            ///< the first round's job (seed and threads serve falsify too)
  int rounds = 1;                 ///< 1..kMaxFalsifyRounds
  long falsify_budget = 500;      ///< evaluations of each round's falsify, 1..kMaxFalsifyBudget
  /// Called after each round (the CLI prints its line), with the round's tune result.
  std::function<void(const FalsifyRound&, const TuneJobResult&)> on_round;

  /// rounds and falsify_budget in range, and tune valid; *why names the field.
  bool IsValid(std::string* why) const;
};

struct TuneRoundsResult {
  TuneJobResult last;             ///< the last round's tune
  std::vector<FalsifyRound> rounds;
  bool falsified = false;         ///< the last round's gains were still falsified
};

/// Runs the rounds on `setup`, whose problem gains a scenario "falsified_roundK" per counterexample added. Throws
/// InputError for options that fail IsValid and for a problem without an uncertainty set or a spec
/// (falsify_target), and whatever run_tune_job throws.
TuneRoundsResult run_tune_rounds(ProblemSetup& setup, const TuneRoundsOptions& options);

}  // namespace deltatune
