#include <deltatune/control/loop.hpp>
#include <deltatune/base/name_table.hpp>

#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<DelayKind> kDelayKindNames[] = {{DelayKind::computation, "computation"},
                                                 {DelayKind::measurement, "measurement"}};
}  // namespace

const char* to_string(DelayKind k) { return name_in(kDelayKindNames, k); }

DelayKind parse_delay_kind(std::string_view n) {
  if (const DelayKind* k = value_in(kDelayKindNames, n)) return *k;
  throw std::invalid_argument(
      fmt::format("unknown delay kind '{}': expected {}", n, names_in(kDelayKindNames, ", ", " or ")));
}

bool LoopOptions::first_fault(Fault* fault) const {
  auto bad = [&](const char* key, double value, std::string expected) {
    if (fault) *fault = Fault{key, value, std::move(expected)};
    return true;
  };
  if (!(std::isfinite(period) && period > 0)) return bad("period", period, "a period > 0 s");
  if (!(torque_limit > 0)) return bad("torque_limit", torque_limit, "a torque > 0 N m");
  if (encoder_counts < 0) return bad("encoder_counts", encoder_counts, "a count >= 0 (0 = ideal)");
  if (delay_steps < 0 || delay_steps > kMaxDelaySteps)
    return bad("delay_steps", delay_steps, fmt::format("an integer in 0..{}", kMaxDelaySteps));
  return false;
}

bool LoopOptions::IsValid(std::string* why) const {
  Fault f;
  if (!first_fault(&f)) return true;
  if (why) *why = fmt::format("loop.{} = {}: expected {}", f.key, f.value, f.expected);
  return false;
}

}  // namespace deltatune
