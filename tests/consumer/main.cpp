// Runs the tuned law from an installed deltatune: read a gains file, build the real-time controller once, then
// one update() per tick. Prints the torque of one tick and checks it against the library's control law.
#include <deltatune/control/realtime.hpp>
#include <deltatune/io/problem_io.hpp>

#include <cstdio>

int main(int argc, char** argv) {
  if (argc != 2) return std::fprintf(stderr, "usage: consumer GAINS.yaml\n"), 2;
  using namespace deltatune;
  const GainsFile gf = load_gains(argv[1], 12.0);                    // outside the loop: may allocate, may throw
  LoopOptions loop;                                                   // the loop's constants (control/loop.hpp)
  loop.torque_limit = 3.4;                                            // N m, joint side
  const RealtimeController ctl(ControllerType::npdsmc, gf.si, loop);  // SI joint side
  const Vec3 q_d(0.10, -0.05, 0.20), qd_d(0.5, 0.0, -0.5);           // reference [rad], [rad/s]
  const Vec3 q(0.09, -0.04, 0.21), qd(0.4, 0.1, -0.4);                // measurement
  const Vec3 tau = ctl.update(q_d, qd_d, q, qd);                      // one tick: no allocation, noexcept
  std::printf("tau = [%.6f, %.6f, %.6f] N m\n", tau[0], tau[1], tau[2]);
  const Vec3 law = control_torque(ControllerType::npdsmc, gf.si, q_d - q, qd_d - qd);
  return (tau - law).cwiseAbs().maxCoeff() == 0.0 && !ctl.fault() ? 0 : 1;
}
