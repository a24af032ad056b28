#!/usr/bin/env bash
# Runs the README's Slurm job-array script on a one-node Slurm cluster started here (slurmctld +
# slurmd + munge from the Debian packages, no accounting), then checks the result:
#   1. the array's shards, merged (a copy and --virtual), equal one unsharded run, dataset for
#      dataset (h5diff);
#   2. one task SIGKILLed mid-run and re-queued (scontrol requeue) completes its shard with
#      --resume, and the merge still equals the unsharded run.
# Stops every daemon it started. Needs root (it installs packages and starts daemons).
# Usage: tools/slurm-ci.sh RAYCAST_GEN_BINARY [WORK_DIR]
set -euo pipefail
gen=$(realpath "${1:?usage: tools/slurm-ci.sh RAYCAST_GEN_BINARY [WORK_DIR]}")
work=$(realpath -m "${2:-$(mktemp -d)}")
readme=$(dirname "$0")/../README.md
export DEBIAN_FRONTEND=noninteractive
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null || ! command -v h5diff >/dev/null; then
  apt-get update -q
  apt-get install -y -q slurm-wlm munge hdf5-tools >/dev/null
fi

mkdir -p "$work"/{etc,spool/ctld,spool/d,log,run,bin}
host=$(hostname -s)
pids=()
cleanup() {
  scancel --quiet --full --signal=KILL -u root 2>/dev/null || true
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

# munge: its own key and socket under $work, so nothing on the machine is touched.
dd if=/dev/urandom of="$work/etc/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/etc/munge.key"
munged --force --key-file="$work/etc/munge.key" --socket="$work/run/munge.sock" \
  --pid-file="$work/run/munged.pid" --log-file="$work/log/munged.log" --seed-file="$work/run/munge.seed" \
  --foreground >"$work/log/munged.out" 2>&1 &
pids+=($!)
export MUNGE_SOCKET="$work/run/munge.sock"

cpus=$(nproc)
mem=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512))
cat >"$work/etc/slurm.conf" <<EOF
ClusterName=ci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/run/munge.sock
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmctldPort=46817
SlurmdPort=46818
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/etc/slurm.conf"
# Wait for munge before the Slurm daemons authenticate with it.
for _ in $(seq 50); do [ -S "$MUNGE_SOCKET" ] && break; sleep 0.1; done
slurmctld -D -i -f "$SLURM_CONF" >"$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/log/slurmd.out" 2>&1 &
pids+=($!)
for i in $(seq 120); do
  state=$(sinfo -h -n "$host" -o %t 2>/dev/null || true)
  [ "$state" = idle ] && break
  [ "$i" = 120 ] && { echo "slurm: node never became idle (state '$state')"; tail -20 "$work"/log/*.log; exit 1; }
  sleep 0.5
done
echo "slurm: one-node cluster up ($host, $cpus CPUs)"

# The job script is the README's, taken from the block after the slurm-job marker.
awk '/<!-- slurm-job -->/ {f=1; next} f && /^```sh/ {g=1; next} g && /^```/ {exit} g {print}' \
  "$readme" >"$work/set2.sbatch"
grep -q '^#SBATCH --array' "$work/set2.sbatch" || { echo "no job script found in README.md"; exit 1; }
ln -sf "$gen" "$work/bin/raycast-gen"
export PATH="$work/bin:$PATH"

n=1200 shards=4
cd "$work"
submit() { # array, log name, extra sbatch options...
  local array=$1 log=$2; shift 2
  sbatch --parsable --export=ALL,N=$n --array="$array" --cpus-per-task=1 \
    --output="$work/log/$log-%a.out" "$@" set2.sbatch
}
same() { # file: equals the unsharded run dataset for dataset (and in every attribute)
  # The images by their per-sample digests (verify reads every image back against its digest;
  # h5diff over 1,200 full images takes minutes), everything else value by value.
  "$gen" verify "$1" >/dev/null || { "$gen" verify "$1"; exit 1; }
  if h5diff -c --exclude-path /depth --exclude-path /label --exclude-path /instance \
    single.h5 "$1" >/dev/null; then
    echo "slurm: $1 equals the unsharded run"
  else
    h5diff -c --exclude-path /depth --exclude-path /label --exclude-path /instance \
      single.h5 "$1" | head -20
    echo "slurm: $1 differs from the unsharded run"
    exit 1
  fi
}
"$gen" --set 2 --n $n --seed 1 --threads "$cpus" --out single.h5 >/dev/null 2>&1
if ! job=$(submit 0-$((shards - 1)) task --wait); then
  echo "slurm: the job array failed:"; tail -5 "$work"/log/task-*.out; exit 1
fi
echo "slurm: job array of $shards tasks done"
"$gen" merge shards/set2-*.h5 --out merged.h5 >/dev/null
"$gen" merge --virtual shards/set2-*.h5 --out virtual.h5 >/dev/null
same merged.h5
same virtual.h5

# Run task 2 again from scratch (re-queued, so it keeps its place in the array of 4), kill it
# mid-run with SIGKILL (as a node failure or the OOM killer would), and re-queue it once more.
wait_gone() {
  for _ in $(seq 1200); do
    [ -z "$(squeue -h -j "$job" -o %i)" ] && return 0
    sleep 0.1
  done
  echo "slurm: job $job never finished"; exit 1
}
rm shards/set2-002.h5 log/task-2.out
requeue() { # a re-queued job waits out a begin-time delay: make it eligible now
  scontrol requeue "${job}_2"
  scontrol update JobId="${job}_2" StartTime=now
}
requeue
for i in $(seq 1200); do
  grep -q committed log/task-2.out 2>/dev/null && break
  [ "$i" = 1200 ] && { echo "slurm: task 2 never committed a sample"; cat log/task-2.out; exit 1; }
  sleep 0.05
done
pkill -KILL -f "raycast-gen --set 2 --n $n" || true
wait_gone
if "$gen" verify shards/set2-002.h5 | grep -q "incomplete"; then
  echo "slurm: task 2 killed mid-run: $("$gen" verify shards/set2-002.h5 | head -1)"
else
  echo "slurm: task 2 was not cut short by the kill"; "$gen" verify shards/set2-002.h5; exit 1
fi
# Wait for the resumed run's last line: a re-queued job can be briefly invisible to squeue.
rm -f log/task-2.out
requeue
for i in $(seq 3000); do
  grep -q "already present" log/task-2.out 2>/dev/null && break
  [ "$i" = 3000 ] && { echo "slurm: the re-queued task 2 never finished"; cat log/task-2.out; exit 1; }
  sleep 0.1
done
wait_gone
echo "slurm: re-queued task 2: $(tail -1 log/task-2.out)"
"$gen" merge --force shards/set2-*.h5 --out merged.h5 >/dev/null
"$gen" merge --virtual --force shards/set2-*.h5 --out virtual.h5 >/dev/null
same merged.h5
same virtual.h5
echo "slurm: job array, kill and re-queue: all merges equal the unsharded run"
