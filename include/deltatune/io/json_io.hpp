#pragma once
// JSON documents of the library's results: the one writer of every command's --json output (and of `export
// --format json`). Keys keep the order they are written in (nlohmann::ordered_json). Units are SI unless a key's
// suffix names another (`_mm`, `_deg`, `_db`); a non-finite number is written as null (JSON has no NaN).

#include <deltatune/control/controller.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/simulator.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace deltatune {

using Json = nlohmann::ordered_json;

/// The document as text, indented by 2, with a final newline. Invalid UTF-8 in a string (a note or a path from an
/// input file) becomes U+FFFD instead of an exception.
std::string json_text(const Json& j);

// ---- common types
Json vec_json(const Vec3& v);
/// A JSON number, or null for a non-finite value (no NaN is ever printed as a result).
Json jnum(double v);
Json mat_json(const Mat3& m);
Json gains_json(const Gains& g);
Json metrics_json(const Metrics& m);

// ---- certify, bounds, margins, export

// ---- tune, fit, falsify

}  // namespace deltatune
