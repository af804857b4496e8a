#!/usr/bin/env bash
# Issue 18's measurement: the README's two commands on a fresh clone with an empty target
# folder, each under /usr/bin/time -v, with the load before and after. Run it on a quiet
# machine (nothing else running); ~/.cargo's registry must hold the crates (nothing is
# downloaded). Real-data tests are skipped, as in a newcomer's shell.
# Usage: bench/fresh-clone-setup.sh REPO DEST_DIR LOG_PREFIX
#   e.g. bench/fresh-clone-setup.sh . /tmp/fresh /tmp/fresh-setup  (writes /tmp/fresh-setup-*.log)
set -u
if [ $# -ne 3 ]; then sed -n 2,8p "$0" >&2; exit 2; fi
REPO=$1; DEST=$2; LOG=$3
rm -rf "$DEST" && git clone -q "$REPO" "$DEST" && cd "$DEST" || exit 1
unset SONARMATCH_WATERTANK
echo "commit $(git log --oneline -1)"
echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2) (family $(grep -m1 'cpu family' /proc/cpuinfo | cut -d: -f2 | tr -d ' '), model $(grep -m1 '^model[[:space:]]' /proc/cpuinfo | cut -d: -f2 | tr -d ' ')), kernel $(uname -r), $(nproc) cores"
echo "load before: $(cat /proc/loadavg)"
s=$(date +%s); echo "start $(date -u +%T)"
/usr/bin/time -v cargo run --release -p sonarmatch-cli -- demo > "$LOG-demo.log" 2> "$LOG-demo.err"
echo "demo rc=$? $(( $(date +%s) - s )) s (build and demo), $(date -u +%T)"
grep "Finished" "$LOG-demo.err" | head -1
m=$(date +%s)
/usr/bin/time -v cargo test --release --workspace > "$LOG-test.log" 2> "$LOG-test.err"
echo "test rc=$? $(( $(date +%s) - m )) s; both commands $(( $(date +%s) - s )) s, $(date -u +%T)"
grep "Finished" "$LOG-test.err" | head -1
grep "test result" "$LOG-test.log" | sort | uniq -c | sort -rn | head -3
echo "load after: $(cat /proc/loadavg)"
ls -l target/release/sonarmatch
