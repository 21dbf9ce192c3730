#!/usr/bin/env bash
# End-to-end test of deploy/slurm on a one-node Slurm cluster on this machine (run as root, with
# Debian's slurm-wlm and munge installed; .ci/run installs them):
#   deploy/slurm/local-cluster-test.sh CAMPAIGN N WORKDIR
# Starts munged, slurmctld and slurmd (proctrack/linuxproc, task/none: no cgroups needed),
# submits CAMPAIGN as N shards plus the merge job with submit.sh, waits, and checks that the
# merged realisations.csv and summary.json equal a single run's. Stops the daemons on exit.
# DPMC names the dpmc binary (default: dpmc on PATH).
set -euo pipefail
campaign=$(realpath "$1"); n=$2; work=$(realpath -m "$3")
here=$(cd "$(dirname "$0")" && pwd)
export DPMC=${DPMC:-$(command -v dpmc)}
for tool in munged slurmctld slurmd sbatch squeue; do
  command -v "$tool" >/dev/null || { echo "$0: $tool not found; apt-get install slurm-wlm munge" >&2; exit 3; }
done
[ "$(id -u)" = 0 ] || { echo "$0: run as root (slurmd runs jobs as the submitting user)" >&2; exit 3; }

rm -rf "$work"; mkdir -p "$work"/{state,spool,log,munge,out}
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
export SLURM_CONF=$work/slurm.conf
cat > "$SLURM_CONF" <<CONF
ClusterName=dpmc-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$host NodeAddr=127.0.0.1 NodeHostname=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF

# munge: a fresh key and socket of our own, so a system munged is left alone.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
sock=$work/munge/munge.socket
munged --force --key-file="$work/munge/munge.key" --socket="$sock" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/log/munged.log" --seed-file="$work/munge/seed"
cleanup() {
  for p in slurmd slurmctld; do [ -f "$work/$p.pid" ] && kill "$(cat "$work/$p.pid")" 2>/dev/null || true; done
  [ -f "$work/munge/munged.pid" ] && kill "$(cat "$work/munge/munged.pid")" 2>/dev/null || true
}
trap cleanup EXIT
# Slurm finds munge's socket through this (the auth plugin option).
echo "AuthInfo=socket=$sock" >> "$SLURM_CONF"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
  sinfo -h -o %T 2>/dev/null | grep -Eq '^(idle|mixed|allocated)' && break
  sleep 1
done
sinfo -h -o "%N %T" || { cat "$work"/log/*.log >&2; exit 1; }

# The single run the merge must reproduce.
"$DPMC" run "$campaign" --backend cpu --out "$work/single" 2>"$work/log/single.log"

# The shards and the merge, as a user submits them.
export DPMC_BACKEND=cpu
"$here/submit.sh" "$campaign" "$work/out" "$n" --cpus-per-task=1 --time=00:10:00 | tee "$work/log/submit.txt"
for _ in $(seq 300); do
  [ -f "$work/out/merged/manifest.toml" ] && break
  [ -z "$(squeue -h -o %i)" ] && break
  sleep 1
done
if [ ! -f "$work/out/merged/manifest.toml" ]; then
  echo "$0: no merged result; job logs:" >&2
  tail -n 20 "$work"/out/*.log "$work"/log/slurm*.log >&2 || true
  exit 1
fi
for f in realisations.csv summary.json; do
  cmp "$work/single/$f" "$work/out/merged/$f" || { echo "$0: merged $f differs from the single run's" >&2; exit 1; }
done
shards=$(ls -d "$work"/out/shard-*-of-"$n" | wc -l)
[ "$shards" = "$n" ] || { echo "$0: $shards shard folders, expected $n" >&2; exit 1; }
echo "ok: $n Slurm array tasks merged by an afterok job equal the single run ($(($(wc -l < "$work/single/realisations.csv") - 1)) realisations)"
