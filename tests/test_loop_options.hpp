#pragma once
// A sampled loop for the tests of the linear analysis: 1 ms period, `delay` periods, and with `backward_difference`
// an encoder (its velocity the backward difference of positions), else a measured velocity.
#include <deltatune/control/loop.hpp>

namespace deltatune::test {

inline LoopOptions loop_1ms(int delay, bool backward_difference) {
  LoopOptions l;
  l.period = 1e-3;
  l.delay_steps = delay;
  l.encoder_counts = backward_difference ? 4096 : 0;
  return l;
}

}  // namespace deltatune::test
