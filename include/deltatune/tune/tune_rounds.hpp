#pragma once
// Counterexample-guided tuning (tune --falsify-rounds): tune, falsify the result over the problem's uncertainty
// set, add the worst case as a scenario and tune again from the last gains.

#include <string>

namespace deltatune {

/// One round of counterexample-guided tuning: tune, then falsify the result.
struct FalsifyRound {
  int round = 0;
  double nominal_rmse = 0;  ///< [m] the tuned gains on the first tuned scenario
  long tune_evaluations = 0;
  bool feasible = false;  ///< the tune found a feasible set (else the round ends the loop unfalsified)
  long falsify_evaluations = 0;
  double worst_rho = 0;  ///< falsify's lowest rho on the round's gains
  std::string binding;   ///< its clause
  std::string added;     ///< the scenario added for the next round; empty when none
  std::string point;     ///< the worst point, dimension by dimension
  std::string note;      ///< why the rounds stopped with a counterexample left, when they did
};

}  // namespace deltatune
