#pragma once
// The statistics of a problem's sampled plants moved to sim (they simulate the sampled plants against the spec;
// they are not a search). This forwarding header keeps the falsify command's include; include
// <deltatune/sim/sample_statistics.hpp> instead.
#include <deltatune/sim/sample_statistics.hpp>
