#!/usr/bin/env bash
# The SLURM script of docs/sweeps.md, run for real: starts munged,
# slurmctld and slurmd on localhost (a one-node cluster in a temporary
# folder), submits the script read from the doc as an array of 4 shards,
# cancels one task while it runs, checks that merge refuses naming that
# shard's points, resubmits the task, merges, and compares the merged rows
# with an unsharded run (wall-clock columns dropped). Stops every daemon it
# started, by PID. Linux only; installs slurm-wlm and munge with apt-get
# when they are missing, and says it skipped when it cannot.
# Usage: tools/slurm-test.sh (after cargo build --release -p xtask)
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
bin=$repo/target/release/xtask

skip() {
  echo "slurm-test: SKIPPED: $*"
  exit 0
}
[ "$(uname -s)" = Linux ] || skip "not Linux"
[ -x "$bin" ] || { echo "slurm-test: build first: cargo build --release -p xtask" >&2; exit 1; }
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  command -v apt-get >/dev/null || skip "slurm-wlm is not installed and there is no apt-get"
  [ "$(id -u)" = 0 ] || skip "slurm-wlm is not installed and installing it needs root"
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null; } ||
    skip "apt-get cannot install slurm-wlm and munge here"
fi
[ "$(id -u)" = 0 ] || skip "the daemons run as root here (SlurmUser=root)"

t=$(mktemp -d /tmp/cesmpc-slurm.XXXXXX)
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  if [ "${keep:-0}" != 1 ]; then rm -rf "$t"; fi
}
trap cleanup EXIT
fail() {
  echo "slurm-test: FAILED: $*" >&2
  for log in "$t"/*.log "$t"/out/logs/*; do [ -f "$log" ] && { echo "--- $log"; tail -n 20 "$log"; } >&2; done
  exit 1
}

# munge, with its own key, socket and files under $t.
mkdir -p "$t/munge" "$t/state" "$t/spool" "$t/out/logs"
chmod 700 "$t/munge"
dd if=/dev/urandom of="$t/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$t/munge/munge.key"
munged --foreground --force --key-file="$t/munge/munge.key" --socket="$t/munge/munge.sock" \
  --pid-file="$t/munge/munged.pid" --seed-file="$t/munge/munged.seed" --log-file="$t/munged.log" &
pids+=($!)

host=$(hostname -s)
cat > "$t/slurm.conf" <<EOF
ClusterName=cesmpc-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$t/munge/munge.sock
CredType=cred/munge
StateSaveLocation=$t/state
SlurmdSpoolDir=$t/spool
SlurmctldPidFile=$t/slurmctld.pid
SlurmdPidFile=$t/slurmd.pid
SlurmctldLogFile=$t/slurmctld.log
SlurmdLogFile=$t/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$t/slurm.conf
for _ in $(seq 50); do [ -S "$t/munge/munge.sock" ] && break; sleep 0.1; done
slurmctld -D -i > "$t/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D > "$t/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  [ "$(sinfo -h -o %T 2>/dev/null)" = idle ] && break
  sleep 0.2
done
[ "$(sinfo -h -o %T 2>/dev/null)" = idle ] || fail "the node did not come up ($(sinfo -h -o %T 2>&1))"

# The script exactly as docs/sweeps.md gives it.
awk '/<!-- slurm-script:begin -->/{on=1; next} /<!-- slurm-script:end -->/{on=0} on && !/^```/' \
  docs/sweeps.md > "$t/sweep.sbatch"
head -n 1 "$t/sweep.sbatch" | grep -q '^#!' || fail "no script between the slurm-script markers of docs/sweeps.md"

# A small sweep: 4 shards of 3 points, each point a 60 s run of the
# large-error scenario (about 0.3 s of computing), so that a shard runs
# long enough to be cancelled after its first point.
cat > "$t/sweep.toml" <<EOF
name = "slurm-test"
base = "$repo/scenarios/large-error.toml"
controllers = ["ces-mpc-r1e-8"]

[[axis]]
field = "controller.ces-mpc-r1e-8.lambda"
values = [0.0, 0.5, 1.0, 2.0, 3.0, 5.0]

[[axis]]
field = "run.duration"
values = [60.0, 61.0]
EOF
submit() {
  sbatch --parsable --array="$1" --cpus-per-task=1 --output="$t/out/logs/shard-%a.out" \
    --export=ALL,SWEEP="$t/sweep.toml",OUT="$t/out",SHARDS=4 "$t/sweep.sbatch"
}
wait_job() {
  for _ in $(seq 600); do
    [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
    sleep 0.2
  done
  fail "job $1 did not end"
}
started=$(date +%s)
job=$(submit 0-3)
# Cancel task 1 once it has written its first point, while it runs on.
rows() { [ -f "$t/out/shard-1/results.csv" ] && wc -l < "$t/out/shard-1/results.csv" || echo 0; }
for _ in $(seq 600); do [ "$(rows)" -ge 2 ] && break; sleep 0.05; done
scancel "${job}_1"
wait_job "$job"
echo "slurm-test: array $job ended, task 1 cancelled after $(($(rows) - 1)) of its 3 points"

if "$bin" merge "$t"/out/shard-* --check > "$t/check.txt" 2>&1; then
  fail "merge --check passed with a cancelled shard: $(cat "$t/check.txt")"
fi
grep -q "missing" "$t/check.txt" || fail "merge --check did not name the missing points: $(cat "$t/check.txt")"
echo "slurm-test: merge --check refused: $(grep missing "$t/check.txt")"

job2=$(submit 1)
wait_job "$job2"
"$bin" merge "$t"/out/shard-* --out "$t/out/all" > "$t/merge.txt" 2>&1 || fail "merge: $(cat "$t/merge.txt")"
[ -f "$t/out/all/report.html" ] && [ -f "$t/out/all/sweep.json" ] || fail "merge wrote no report.html or sweep.json"
ls "$t"/out/all/*.svg > /dev/null 2>&1 || fail "merge wrote no figures"
[ "$(grep -c '^sweep slurm-test' "$t/out/logs/shard-1.out")" = 2 ] ||
  fail "the log of shard 1 under the output folder does not hold both of its runs"

"$bin" sweep "$t/sweep.toml" --threads 2 --out "$t/full" > "$t/full.txt" 2>&1 || fail "unsharded sweep: $(cat "$t/full.txt")"
python3 - "$t/full/results.csv" "$t/out/all/results.csv" <<'EOF' || fail "merged rows differ from the unsharded run"
import csv, sys
def rows(path):
    with open(path, newline="") as f:
        table = list(csv.reader(f))
    keep = [i for i, name in enumerate(table[0]) if not name.startswith(("wall_time", "step_time"))]
    return [[r[i] for i in keep] for r in table]
full, merged = rows(sys.argv[1]), rows(sys.argv[2])
if full != merged:
    sys.exit(f"{len(full)} rows unsharded, {len(merged)} merged; first difference: "
             + next((f"{a} != {b}" for a, b in zip(full, merged) if a != b), "length"))
print(f"slurm-test: {len(full) - 1} merged rows equal the unsharded run's (wall-clock columns dropped)")
EOF
echo "slurm-test: passed in $(($(date +%s) - started)) s after the cluster started"
