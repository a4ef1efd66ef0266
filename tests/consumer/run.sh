#!/usr/bin/env bash
# ctest: install this build into a temporary prefix, configure, build and run tests/consumer against it.
#   run.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$1"
src="$2"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/deltatune-consumer-XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" > "$tmp/install.log"
test -f "$tmp/prefix/include/deltatune/control/realtime.hpp"
config="$(find "$tmp/prefix" -name deltatuneConfig.cmake)"
test -n "$config" && test -f "$(dirname "$config")/deltatuneConfigVersion.cmake"
cmake -S "$src/tests/consumer" -B "$tmp/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release > "$tmp/configure.log"
cmake --build "$tmp/build" -j2 > "$tmp/build.log" || { cat "$tmp/build.log"; exit 1; }
"$tmp/build/consumer" "$src/configs/tuned-paper-case1.yaml"
