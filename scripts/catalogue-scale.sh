#!/usr/bin/env bash
# The nightly regression at catalogue scale (issue 14), measured: generate COUNT machines,
# make their baseline, then time `recovol regress` against it RUNS times and report the best
# run (the machine is shared: the best run is the one least slowed by other work; every run's
# time and the load average before it are printed), configs per second, the configs that take
# the most simulations and their own wall time, and what a catalogue of 1000 machines on 8
# shards needs at that rate.
#
#   scripts/catalogue-scale.sh [COUNT [SEED [RUNS]]]     # defaults: 200 1 3
#
# Uses target/release/recovol (built first when missing; RECOVOL=path overrides) and python3
# for the summary. WORK=dir keeps the catalogue, baseline and run outputs there (default: a
# temporary folder, removed at the end).
set -euo pipefail

count=${1:-200}
seed=${2:-1}
runs=${3:-3}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${RECOVOL:-$root/target/release/recovol}
if [ ! -x "$bin" ]; then
    (cd "$root" && cargo build --release)
fi
if [ -n "${WORK:-}" ]; then
    work=$WORK
    mkdir -p "$work"
else
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
fi
cat="$work/catalogue"
baseline="$work/baseline.json"
rm -rf "$cat" "$baseline"

now() { date +%s.%N; }
load() { cut -d' ' -f1-3 /proc/loadavg; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }

echo "machine: $(nproc) cores, $(uname -sm); $("$bin" --version | head -1)"
t0=$(now)
"$bin" catalogue generate --count "$count" --seed "$seed" --out "$cat" >/dev/null
t1=$(now)
echo "generate $count machines (seed $seed): $(elapsed "$t0" "$t1") s"

echo "load before --update: $(load)"
t0=$(now)
if ! "$bin" regress "$cat" --baseline "$baseline" --update --out "$work/update.json" \
    >/dev/null 2>"$work/update.err"; then
    cat "$work/update.err" >&2
    echo "regress --update failed: a generated machine does not optimise (a finding)" >&2
    exit 1
fi
t1=$(now)
echo "regress --update: $(elapsed "$t0" "$t1") s"

for r in $(seq 1 "$runs"); do
    l=$(load)
    t0=$(now)
    code=0
    "$bin" regress "$cat" --baseline "$baseline" --out "$work/run-$r.json" >/dev/null || code=$?
    t1=$(now)
    echo "run $r: $(elapsed "$t0" "$t1") s (exit $code; load before: $l)"
    echo "$r $(elapsed "$t0" "$t1") $code" >>"$work/times.txt"
done

# The configs with the most simulations, each optimised alone for its wall time.
top=$(python3 - "$work/update.json" <<'EOF'
import json, sys
run = json.load(open(sys.argv[1]))
cases = sorted(run["cases"], key=lambda c: -c["current"]["simulations"])
print(" ".join(c["config"] for c in cases[:3]))
EOF
)
for f in $top; do
    "$bin" optimize "$cat/$f" --json >"$work/optimize-$f.json"
done

python3 - "$work" "$count" <<'EOF'
import json, os, statistics, sys
work, count = sys.argv[1], int(sys.argv[2])
times = [l.split() for l in open(os.path.join(work, "times.txt"))]
best = min(float(t) for _, t, _ in times)
index = {m["file"]: m for m in json.load(open(os.path.join(work, "catalogue", "catalogue.json")))["machines"]}
run = json.load(open(os.path.join(work, "update.json")))
sims = [(c["current"]["simulations"], c["config"]) for c in run["cases"]]
total = sum(s for s, _ in sims)
rate = count / best
print()
print(f"best of {len(times)} runs: {best:.1f} s for {count} configs = {rate:.2f} configs/s "
      f"({total} simulations, {total / best:.0f} per second)")
print(f"exit codes: {sorted(set(c for _, _, c in times))} (0: every case within tolerance)")
by = {}
for s, f in sims:
    by.setdefault(index[f]["precharge_source"], []).append(s)
for src, v in sorted(by.items()):
    print(f"  precharge_source {src}: {len(v)} configs, simulations median {statistics.median(v):.0f}, "
          f"max {max(v)}, total {sum(v)}")
print("most simulations:")
for s, f in sorted(sims, reverse=True)[:3]:
    m = index[f]
    o = os.path.join(work, f"optimize-{f}.json")
    extra = ""
    if os.path.exists(o):
        r = json.load(open(o))
        binding = ", ".join(b["name"] for b in r["binding"]) or "none"
        extra = (f"; alone {r['wall_time_s']:.2f} s ({1e3 * r['wall_time_s'] / r['simulations']:.2f} ms "
                 f"per simulation), steady after {r['steady']['cycles']} cycles, binding: {binding}")
    print(f"  {f}: {s} simulations; {m['series']} {m['bore_m']*1e3:.0f} x {m['stroke_m']*1e3:.0f} mm, "
          f"{m['mass_kg']} kg, precharge_source {m['precharge_source']}{extra}")
shard = 1000 / 8
print(f"1000 machines on 8 shards: {shard:.0f} configs per shard at {rate:.2f} configs/s = "
      f"{shard / rate:.0f} s ({shard / rate / 60:.1f} min) per shard, plus the build")
EOF
