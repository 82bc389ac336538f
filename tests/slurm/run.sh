#!/usr/bin/env bash
# End-to-end test of profiles/slurm on a throw-away single-node SLURM cluster on this machine.
#
#   bash tests/slurm/run.sh            (as root; `make test-slurm` runs it with .venv on PATH)
#
# 1. installs Debian's slurm-wlm and munge if missing, creates a munge key if there is none;
# 2. starts a private munged, slurmctld and slurmd whose config, state, spool, pid and log files all
#    live in one temporary directory (SLURM_CONF points there; nothing under /etc is changed);
# 3. runs the tiny study (config/test/tiny.yaml) through the SLURM executor with
#    --workflow-profile profiles/slurm in one temporary copy of the project, and checks that every
#    job completed and that the simulate trials were packed into group jobs;
# 4. runs the same targets locally (--cores 2) in a second copy and checks that both give the same
#    data (pyarrow Table.equals for every parquet file, equal CSV tables and JSON gains);
# 5. stops every daemon it started (trap on EXIT) and prints the elapsed time and PASS or FAIL.
#
# Environment: SLURM_TEST_KEEP=1 keeps the temporary directory (its path is printed);
# SLURM_TEST_TARGETS overrides the targets (default below).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
HERE="$ROOT/tests/slurm"
if [[ -x "$ROOT/.venv/bin/snakemake" ]]; then
    export PATH="$ROOT/.venv/bin:$PATH"
fi
PYTHON="$(command -v python)"
# Exercises gains, simulate (grouped), ip and tables; closed_form and appendix1 are one job each.
TARGETS=(${SLURM_TEST_TARGETS:-results/tables/human_comparison.csv results/tables/ip_summary.parquet
         results/closed_form/ip_curves.parquet results/appendix1/single_pendulum_ip.parquet})
CONFIG=config/test/tiny.yaml
PARTITION=debug          # the generated cluster's one partition, passed on the command line below
GROUP_COMPONENTS=10      # must match group-components in profiles/slurm/config.yaml

START=$(date +%s)
STATUS=FAIL
WORK=""
DAEMON_PIDS=()           # slurmd, slurmctld (killed in this order)
MUNGED_PID=""

log() { printf '[slurm-test %s] %s\n' "$(date +%H:%M:%S)" "$*"; }
fail() { log "ERROR: $*"; exit 1; }

cleanup() {
    local rc=$?
    set +e
    if [[ -n "${SLURM_CONF:-}" && -f "${SLURM_CONF:-}" ]] && ((${#DAEMON_PIDS[@]})); then
        # cancel whatever is still queued or running on the test cluster (only ours: SLURM_CONF)
        scancel --quiet --state=PENDING,RUNNING --full 2>/dev/null
        for _ in $(seq 20); do
            [[ -z "$(squeue -h -t PENDING,RUNNING,COMPLETING -o %i 2>/dev/null)" ]] && break
            sleep 0.5
        done
    fi
    local pid
    for pid in "${DAEMON_PIDS[@]}" $MUNGED_PID; do
        kill -TERM "$pid" 2>/dev/null
    done
    for pid in "${DAEMON_PIDS[@]}" $MUNGED_PID; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        if kill -0 "$pid" 2>/dev/null; then
            log "daemon $pid did not stop on SIGTERM; sending SIGKILL"
            kill -KILL "$pid" 2>/dev/null
        fi
    done
    # job step daemons (slurmstepd) are started by our slurmd; any that outlived it ran under our
    # spool directory
    if [[ -n "$WORK" ]]; then
        for pid in $(pgrep -x slurmstepd 2>/dev/null); do
            if grep -qs "$WORK" "/proc/$pid/environ" "/proc/$pid/cmdline"; then
                kill -KILL "$pid" 2>/dev/null
            fi
        done
    fi
    if [[ $STATUS != PASS && -n "$WORK" && -d "$WORK" ]]; then
        for f in "$WORK"/log/slurmctld.log "$WORK"/log/slurmd.log; do
            [[ -s $f ]] && { echo "---- last lines of $f"; tail -n 25 "$f"; }
        done
    fi
    if [[ -n "$WORK" && -d "$WORK" ]]; then
        if [[ "${SLURM_TEST_KEEP:-0}" == 1 || ($STATUS != PASS && -n "${CI:-}") ]]; then
            log "kept $WORK"
        else
            rm -rf "$WORK"
        fi
    fi
    local elapsed=$(($(date +%s) - START))
    [[ $rc -ne 0 ]] && STATUS=FAIL
    printf 'slurm test: %s in %dm%02ds\n' "$STATUS" $((elapsed / 60)) $((elapsed % 60))
    exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

[[ $EUID -eq 0 ]] || fail "must run as root (it installs packages and starts slurmd)"
command -v snakemake >/dev/null || fail "snakemake not on PATH (run 'make test-slurm', or activate .venv)"

# ---------------------------------------------------------------- 1. packages, munge key
need=()
for exe in slurmctld slurmd sbatch squeue sinfo scontrol scancel; do
    command -v "$exe" >/dev/null || need=(slurm-wlm)
done
command -v munged >/dev/null || need+=(munge)
if ((${#need[@]})); then
    log "installing ${need[*]} (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi
id munge >/dev/null 2>&1 || fail "user 'munge' missing (the munge package creates it)"
KEY=/etc/munge/munge.key
if [[ ! -s $KEY ]]; then
    log "creating $KEY"
    install -d -o munge -g munge -m 0700 /etc/munge
    if command -v mungekey >/dev/null; then
        mungekey --create --keyfile="$KEY"
    else
        dd if=/dev/urandom bs=1 count=1024 of="$KEY" status=none
    fi
    chown munge:munge "$KEY"
    chmod 0600 "$KEY"
fi
log "$(slurmctld -V), $(munged -V 2>&1 | head -n1)"

# ---------------------------------------------------------------- 2. cluster config and daemons
WORK="$(mktemp -d /tmp/slurm-test.XXXXXX)"
chmod 0755 "$WORK"                       # munged runs as 'munge' and needs to reach its directory
mkdir -p "$WORK"/{etc,state,spool,run,log,munge}
chown munge:munge "$WORK/munge"

# a private munged (its own socket, pid, log and seed in $WORK), run as 'munge' like the packaged
# service; it forks into the background and writes its pid file
runuser -u munge -- munged --socket="$WORK/munge/munge.socket.2" --pid-file="$WORK/munge/munged.pid" \
    --log-file="$WORK/munge/munged.log" --seed-file="$WORK/munge/munged.seed" --key-file="$KEY" \
    2>"$WORK/log/munged.err" || fail "munged did not start: $(cat "$WORK/log/munged.err")"
for _ in $(seq 50); do [[ -s "$WORK/munge/munged.pid" ]] && break; sleep 0.1; done
MUNGED_PID="$(cat "$WORK/munge/munged.pid" 2>/dev/null || true)"
[[ -n $MUNGED_PID ]] || fail "munged did not start: $(cat "$WORK/log/munged.err" "$WORK/munge/munged.log" 2>/dev/null)"
munge -n --socket="$WORK/munge/munge.socket.2" | unmunge --socket="$WORK/munge/munge.socket.2" >/dev/null \
    || fail "munge round trip failed"

NODE="$(hostname -s)"
CPUS="$(nproc)"
MEM_MB="$(awk '/^MemTotal:/ {print int($2 / 1024)}' /proc/meminfo)"
read -r CTLD_PORT SLURMD_PORT < <("$PYTHON" - <<'EOF'
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks:
    s.bind(("127.0.0.1", 0))
print(*(s.getsockname()[1] for s in socks))
EOF
)
export SLURM_CONF="$WORK/etc/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# generated by tests/slurm/run.sh: a single-node cluster on localhost, for one test run
ClusterName=dipbalance-test
SlurmctldHost=$NODE(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$WORK/munge/munge.socket.2
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/run/slurmctld.pid
SlurmdPidFile=$WORK/run/slurmd.pid
SlurmctldLogFile=$WORK/log/slurmctld.log
SlurmdLogFile=$WORK/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
# finished jobs stay visible to squeue for a day: the executor polls squeue (no accounting here)
MinJobAge=86400
ReturnToService=2
SlurmdParameters=config_overrides
MailProg=/bin/true
InactiveLimit=0
KillWait=5
Waittime=0
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
log "cluster: node $NODE, $CPUS CPUs, $MEM_MB MB, partition $PARTITION, ports $CTLD_PORT/$SLURMD_PORT, in $WORK"

slurmctld -D -i >"$WORK/log/slurmctld.out" 2>&1 &
DAEMON_PIDS=($!)
for _ in $(seq 100); do scontrol ping >/dev/null 2>&1 && break; sleep 0.2; done
scontrol ping | grep -q UP || fail "slurmctld did not come up"
slurmd -D >"$WORK/log/slurmd.out" 2>&1 &
DAEMON_PIDS=($! "${DAEMON_PIDS[@]}")
state=""
for _ in $(seq 150); do
    state="$(sinfo -h -n "$NODE" -o %t 2>/dev/null || true)"
    [[ $state == idle ]] && break
    sleep 0.2
done
[[ $state == idle ]] || fail "node $NODE is '$state', not idle"
log "node $NODE is idle after $(($(date +%s) - START)) s"

# ---------------------------------------------------------------- 3. the tiny study on SLURM
copy_project() {
    mkdir -p "$1"
    cp -r "$ROOT/Snakefile" "$ROOT/config" "$ROOT/workflow" "$ROOT/profiles" "$1/"
}
copy_project "$WORK/slurm"
copy_project "$WORK/local"

# Inside each job the slurm-jobstep executor starts the rule with srun, after deleting every SLURM_*
# variable except the job's ids, SLURM_CONF included (plugin 0.6.1). A real cluster's srun finds
# /etc/slurm/slurm.conf (or the configless cache) by itself; this test cluster's config is only in
# $WORK, so the jobs get an srun on PATH that puts SLURM_CONF back (from a variable the plugin keeps).
mkdir -p "$WORK/bin"
cat >"$WORK/bin/srun" <<EOF
#!/bin/sh
# tests/slurm/run.sh: srun with this test cluster's config
export SLURM_CONF="\${SLURM_CONF:-\$TEST_CLUSTER_SLURM_CONF}"
exec $(command -v srun) "\$@"
EOF
chmod 0755 "$WORK/bin/srun"
export TEST_CLUSTER_SLURM_CONF="$SLURM_CONF"

log "SLURM run: snakemake --workflow-profile profiles/slurm ... ${TARGETS[*]}"
T0=$(date +%s)
(
    cd "$WORK/slurm"
    export PATH="$WORK/bin:$PATH"
    # Test-only settings on the command line, not in the profile: no accounting here, so poll with
    # squeue (MinJobAge above keeps finished jobs listed) and a short first poll. No account is given: the
    # plugin tries to guess one with sacct, fails (no accounting) and submits without.
    snakemake --workflow-profile profiles/slurm --configfile "$CONFIG" \
        --default-resources "slurm_partition=$PARTITION" \
        --slurm-status-command squeue \
        --slurm-keep-successful-logs --slurm-init-seconds-before-status-checks 5 \
        "${TARGETS[@]}"
) >"$WORK/slurm.log" 2>&1 || { tail -n 60 "$WORK/slurm.log"; fail "snakemake on SLURM failed"; }
SLURM_SECONDS=$(($(date +%s) - T0))
log "SLURM run finished in $SLURM_SECONDS s"

# every submission of this run, with its state and comment (rule_<name>[_wildcards_...])
squeue -h --states=all -o '%i|%T|%k' >"$WORK/squeue.txt"
N_SUB=$(wc -l <"$WORK/squeue.txt")
N_BAD=$(grep -vc '|COMPLETED|' "$WORK/squeue.txt" || true)
N_SIM_SUB=$(grep -c '|rule_trials' "$WORK/squeue.txt" || true)
N_SIM_UNGROUPED=$(grep -c '|rule_simulate' "$WORK/squeue.txt" || true)
log "submissions: $N_SUB in all, $N_SIM_SUB group jobs of simulate, $N_SIM_UNGROUPED single simulate jobs"
cut -d'|' -f3 "$WORK/squeue.txt" | sed -E 's/_wildcards_.*//' | sort | uniq -c | sed 's/^/    /'
((N_BAD == 0)) || { cat "$WORK/squeue.txt"; fail "$N_BAD SLURM jobs did not complete"; }

# ---------------------------------------------------------------- 4. the same targets locally
log "local run: snakemake --cores 2 ..."
T0=$(date +%s)
(cd "$WORK/local" && snakemake --configfile "$CONFIG" --cores 2 "${TARGETS[@]}") >"$WORK/local.log" 2>&1 \
    || { tail -n 60 "$WORK/local.log"; fail "local snakemake failed"; }
LOCAL_SECONDS=$(($(date +%s) - T0))
log "local run finished in $LOCAL_SECONDS s"

"$PYTHON" "$HERE/compare.py" "$WORK/slurm/results" "$WORK/local/results" \
    --group-components "$GROUP_COMPONENTS" --simulate-submissions "$N_SIM_SUB" \
    --ungrouped-simulate "$N_SIM_UNGROUPED" || fail "SLURM and local results differ (or grouping is off)"

STATUS=PASS
log "SLURM ${SLURM_SECONDS} s, local ${LOCAL_SECONDS} s, $N_SUB submissions"
