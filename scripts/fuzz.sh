#!/usr/bin/env bash
# Coverage-guided fuzzing of one parser on the stable toolchain (docs/fuzzing.md):
#
#   scripts/fuzz.sh TARGET [SECONDS]         fuzz TARGET from its seeds (default 900 s)
#   scripts/fuzz.sh TARGET --replay FILE...  run TARGET once on each FILE (a crash)
#   scripts/fuzz.sh --build                  only build the driver
#
# It builds fuzz/libfuzzer (outside the workspace, its own target folder) with LLVM's
# sanitizer-coverage pass through plain -C flags, then runs libFuzzer. New inputs go to
# fuzz/libfuzzer/target/corpus/TARGET/, crashes to .../artifacts/TARGET/; the seeds
# (fuzz/corpus/TARGET/ and fuzz/regressions/TARGET/) are only read.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
driver=$root/fuzz/libfuzzer
usage="usage: scripts/fuzz.sh TARGET [SECONDS] | TARGET --replay FILE... | --build"
[[ $# -ge 1 ]] || { echo "$usage" >&2; exit 2; }

host=$(rustc -vV | sed -n 's/^host: //p')
export CARGO_TARGET_DIR=$driver/target
# --target keeps the flags off build scripts and proc macros, as cargo-fuzz does.
RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing" \
    cargo build --release --quiet --manifest-path "$driver/Cargo.toml" --target "$host"
bin=$CARGO_TARGET_DIR/$host/release/graspbench-libfuzzer
[[ $1 == --build ]] && exit 0

export GRASPBENCH_FUZZ_TARGET=$1
if [[ ${2:-} == --replay ]]; then
    shift 2
    exec "$bin" "$@"
fi
seconds=${2:-900}
work=$CARGO_TARGET_DIR/corpus/$1
artifacts=$CARGO_TARGET_DIR/artifacts/$1
mkdir -p "$work" "$artifacts"
seeds=("$root/fuzz/corpus/$1")
[[ -d $root/fuzz/regressions/$1 ]] && seeds+=("$root/fuzz/regressions/$1")
# -timeout: an input over 10 s is a hang; -rss_limit_mb: over 2 GiB is a memory bomb.
exec "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "$work" "${seeds[@]}"
