#!/usr/bin/env bash
# Runs the Slurm array job of docs/batch.md for real on a single-node Slurm started on this machine,
# and checks that the merged image is bit-identical to one render with the same seed and
# passes, also when one shard is killed mid-run (scontrol requeue) and runs again.
#
#   sudo scripts/slurm-check.sh        (about 45 s; needs root for apt-get and the daemons)
#
# Installs Debian's slurm-wlm and munge when missing, starts munged, slurmctld and slurmd with
# a generated slurm.conf in a temporary directory, submits scripts/slurm/render.sbatch (the
# job docs/batch.md shows, checked to be the same text) and the dependent merge, and stops the
# daemons at the end. The wisp binary is $WISP (default target/release/wisp).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
wisp=$(realpath "${WISP:-$root/target/release/wisp}")
say() { echo "[slurm-check] $*" >&2; }
[[ -x "$wisp" ]] || { say "no wisp binary at $wisp: cargo build --release first"; exit 1; }
[[ $(id -u) -eq 0 ]] || { say "run as root (the daemons and apt-get need it)"; exit 1; }

# The job file is docs/batch.md's, word for word.
python3 - "$root/docs/batch.md" "$root/scripts/slurm/render.sbatch" <<'PY'
import sys
readme, job = open(sys.argv[1]).read(), open(sys.argv[2]).read()
if job.strip() not in readme:
    sys.exit("scripts/slurm/render.sbatch differs from the job docs/batch.md shows")
PY

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurm-wlm and munge"
    apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 || { apt-get update -q >/dev/null; apt-get install -y -q slurm-wlm munge >/dev/null; }
fi

dir=$(mktemp -d /tmp/wisp-slurm.XXXXXX)
host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
mkdir -p "$dir/state" "$dir/spool" "$dir/work/parts"
export SLURM_CONF="$dir/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=wisp
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SchedulerParameters=defer_batch=0
MinJobAge=2
KillWait=2
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
JobRequeue=1
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF

cleanup() {
    scancel --user=root >/dev/null 2>&1 || true
    [[ -f "$dir/slurmd.pid" ]] && kill "$(cat "$dir/slurmd.pid")" 2>/dev/null || true
    [[ -f "$dir/slurmctld.pid" ]] && kill "$(cat "$dir/slurmctld.pid")" 2>/dev/null || true
    [[ -n "${munge_pid:-}" ]] && kill "$munge_pid" 2>/dev/null || true
}
trap cleanup EXIT

say "starting munged, slurmctld and slurmd ($dir)"
mkdir -p /run/munge /var/log/munge /var/lib/munge
chown munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge
[[ -s /etc/munge/munge.key ]] || { dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null; chown munge:munge /etc/munge/munge.key; chmod 400 /etc/munge/munge.key; }
if ! pgrep -x munged >/dev/null; then
    runuser -u munge -- munged
    munge_pid=$(pgrep -x munged | head -n1)
fi
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
    state=$(sinfo -h -N -o %t 2>/dev/null | head -n1 || true)
    [[ "$state" == idle* ]] && break
    sleep 1
done
[[ "${state:-}" == idle* ]] || { say "the node did not come up (state '${state:-}'); logs in $dir"; exit 1; }

wait_for() {  # wait until job $1 (and its array tasks) has left the queue
    for _ in $(seq 600); do
        [[ -z $(squeue -h -j "$1" 2>/dev/null) ]] && return 0
        sleep 1
    done
    say "job $1 did not finish"; return 1
}

cd "$dir/work"
ln -s "$root/scenes" scenes
mkdir -p bin && ln -s "$wisp" bin/wisp
export PATH="$dir/work/bin:$PATH"
start=$(date +%s)

# 1. The array and the dependent merge, exactly as docs/batch.md shows.
array=$(sbatch --parsable "$root/scripts/slurm/render.sbatch")
merge=$(sbatch --parsable --dependency=afterok:"$array" --wrap "wisp merge parts/part-*.exr -o out.exr")
say "submitted array $array and merge $merge"
wait_for "$array"; wait_for "$merge"
[[ -f out.exr ]] || { say "no merged image; logs: $(ls parts)"; cat parts/*.log >&2 || true; exit 1; }
# Shards use the fixed allocation (--light-paths 1024, --samples-per-pass 1 by default), so
# the one render they equal names it.
wisp render scenes/cornell-box --method wis-step --passes 16 --seed 1 --resolution 128x128 \
     --light-paths 1024 --samples-per-pass 1 -o single.exr --quiet
cmp out.exr single.exr && say "merged shards are bit-identical to one render ($(( $(date +%s) - start )) s)"

# 2. The same job with shard 1 killed mid-run and requeued.
rm -f parts/part-*.exr out.exr
array=$(sbatch --parsable "$root/scripts/slurm/render.sbatch")
merge=$(sbatch --parsable --dependency=afterok:"$array" --wrap "wisp merge parts/part-*.exr -o out.exr")
for _ in $(seq 120); do
    [[ $(squeue -h -j "${array}_1" -o %T 2>/dev/null) == RUNNING ]] && break
    sleep 0.5
done
sleep 1
scontrol requeue "${array}_1"
say "requeued the running shard ${array}_1"
# A requeued job waits out a begin time (about two minutes) before it runs again: once it is
# pending, start it at once.
for _ in $(seq 60); do
    [[ $(squeue -h -j "${array}_1" -o %T 2>/dev/null) == PENDING ]] && break
    sleep 0.5
done
scontrol update jobid="${array}_1" StartTime=now >/dev/null 2>&1 || true
restarts=$(scontrol show job "${array}_1" 2>/dev/null | grep -o 'Restarts=[0-9]*' || true)
[[ "$restarts" == Restarts=[1-9]* ]] || { say "shard 1 was not requeued ('$restarts')"; exit 1; }
wait_for "$array"; wait_for "$merge"
[[ -f out.exr ]] || { say "no merged image after the requeue"; exit 1; }
cmp out.exr single.exr && say "with shard 1 killed and requeued ($restarts): still bit-identical"
say "done in $(( $(date +%s) - start )) s"
