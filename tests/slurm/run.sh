#!/usr/bin/env bash
# End-to-end test of profiles/slurm on a throw-away single-node SLURM cluster on this machine.
#
#   bash tests/slurm/run.sh            (as root; `make test-slurm` runs it with .venv-slurm on PATH)
#
# 1. installs Debian's slurm-wlm and munge if missing, creates a munge key if there is none;
# 2. starts a private munged, slurmctld and slurmd whose config, state, spool, pid and log files all
#    live in one temporary directory (SLURM_CONF points there; nothing under /etc is changed);
# 3. runs a small study (config/test/slurm.yaml, the paper's stages of the tiny study) through the SLURM executor with
#    --workflow-profile profiles/slurm in a temporary copy of the project, in the three steps that
#    docs/slurm.md gives (tables; --until fit_grid; the default target), checks that every SLURM
#    job completed and that step 1 packed the trials 10 per submission;
# 4. runs the default target locally (--cores 2) in a second copy and checks with
#    tests/slurm/compare.py that both give the same data (pyarrow Table.equals for every parquet
#    file; same CSV, JSON and Markdown files; recorded wall/CPU timings aside);
# 5. stops every daemon it started (trap on EXIT) and prints the elapsed time and PASS or FAIL.
#
# Environment: SLURM_TEST_TARGETS="a b" runs only step 1, with these targets (they must not depend
# on the fit, e.g. results/tables/human_comparison.csv: ~2 min faster); SLURM_TEST_ARGS adds
# arguments to the SLURM runs; SLURM_TEST_TIMEOUT (s, default 1800) bounds each snakemake run;
# SLURM_TEST_KEEP=1 keeps the temporary directory (also kept on failure under CI).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
HERE="$ROOT/tests/slurm"
if [[ -x "$ROOT/.venv-slurm/bin/snakemake" ]]; then
    export PATH="$ROOT/.venv-slurm/bin:$PATH"
fi
PYTHON="$(command -v python)"
read -r -a TARGETS <<<"${SLURM_TEST_TARGETS:-}"   # empty: the three steps and the default target
TIMEOUT="${SLURM_TEST_TIMEOUT:-1800}"
CONFIG=config/test/slurm.yaml   # the paper's stages only: every SLURM job costs ~10 s here
PARTITION=debug          # the generated cluster's one partition, passed on the command line below

START=$(date +%s)
STATUS=FAIL
WORK=""
DAEMON_PIDS=()           # slurmd, slurmctld (killed in this order)
MUNGED_PID=""
CHILD=""                 # the snakemake run in progress (timeout's pid)

log() { printf '[slurm-test %s] %s\n' "$(date +%H:%M:%S)" "$*"; }
fail() { log "ERROR: $*"; exit 1; }

cleanup() {
    local rc=$?
    set +e
    if [[ -n $CHILD ]] && kill -0 "$CHILD" 2>/dev/null; then
        # interrupted during a run: let snakemake cancel its SLURM jobs and stop (timeout passes
        # SIGTERM on), then SIGKILL whatever is left of it
        log "stopping snakemake (pid $CHILD)"
        kill -TERM "$CHILD" 2>/dev/null
        for _ in $(seq 300); do kill -0 "$CHILD" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$CHILD" 2>/dev/null
    fi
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
command -v snakemake >/dev/null || fail "snakemake not on PATH (run 'make test-slurm', or activate .venv-slurm)"
# trials per group job, as the profile sets it
GROUP_COMPONENTS="$("$PYTHON" -c 'import sys, yaml; print(yaml.safe_load(open(sys.argv[1]))["group-components"]["trials"])' \
    "$ROOT/profiles/slurm/config.yaml")"

# ---------------------------------------------------------------- 1. packages, munge key
missing=""
for exe in slurmctld slurmd sbatch srun squeue sinfo scontrol scancel munged munge unmunge; do
    command -v "$exe" >/dev/null || missing+=" $exe"
done
if [[ -n $missing ]]; then
    log "missing:$missing; installing slurm-wlm and munge with apt-get"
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
if ! runuser -u munge -- test -r "$KEY"; then        # e.g. a key owned by root: use a copy
    install -o munge -g munge -m 0600 "$KEY" "$WORK/munge/munge.key"
    KEY="$WORK/munge/munge.key"
fi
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
slurmd -D -N "$NODE" >"$WORK/log/slurmd.out" 2>&1 &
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

# Runs go in the background so that a signal reaches the trap at once (bash runs traps only
# between commands); the trap then stops the run.
wait_child() {
    CHILD=$1
    local rc=0
    wait "$CHILD" || rc=$?
    CHILD=""
    return $rc
}

# Test-only settings on the command line, not in the profile: no accounting here, so poll with
# squeue (MinJobAge above keeps finished jobs listed) and a short first poll. No account is given:
# the plugin tries to guess one with sacct, fails (no accounting) and submits without.
SLURM_STEP=0
slurm_snakemake() {
    SLURM_STEP=$((SLURM_STEP + 1))
    log "SLURM step $SLURM_STEP: snakemake --workflow-profile profiles/slurm ... ${*:-(default target)}"
    (
        cd "$WORK/slurm"
        export PATH="$WORK/bin:$PATH"
        # shellcheck disable=SC2086
        exec timeout --kill-after=60 "$TIMEOUT" snakemake --workflow-profile profiles/slurm --configfile "$CONFIG" \
            --default-resources "slurm_partition=$PARTITION" \
            --slurm-status-command squeue \
            --slurm-keep-successful-logs --slurm-init-seconds-before-status-checks 5 \
            ${SLURM_TEST_ARGS:-} "$@"
    ) >"$WORK/slurm-$SLURM_STEP.log" 2>&1 &
    wait_child $! || { tail -n 60 "$WORK/slurm-$SLURM_STEP.log"; fail "SLURM step $SLURM_STEP failed (log: slurm-$SLURM_STEP.log)"; }
}
# every SLURM job so far: id|state|comment|CPUs|memory|time limit (comment: rule_<rule or group>[_wildcards_...])
jobs_so_far() { squeue -h --states=all -o '%i|%T|%k|%C|%m|%l'; }
count() { grep -c "$@" || true; }

T0=$(date +%s)
# Step 1 builds the tables of every configured set: all trials of the study, packed 10 a job.
if ((${#TARGETS[@]})); then
    slurm_snakemake "${TARGETS[@]}"
else
    slurm_snakemake results/tables/human_comparison.csv results/tables/ip_summary.parquet
fi
STEP1_TRIALS=$(find "$WORK/slurm/results/sim" -name '*.parquet' 2>/dev/null | wc -l)
STEP1_GROUPS=$(jobs_so_far | count '|rule_trials_simulate')
if ((${#TARGETS[@]} == 0)); then
    # Steps 2 and 3: the fit checkpoint on its own (a checkpoint that finishes while group jobs are
    # pending makes Snakemake 9 regroup them, submit trials twice and stop with a KeyError), then
    # the rest: figures, the fitted optima's sets and the report.
    slurm_snakemake --until fit_grid
    slurm_snakemake
fi
SLURM_SECONDS=$(($(date +%s) - T0))
log "SLURM steps finished in $SLURM_SECONDS s"

jobs_so_far >"$WORK/squeue.txt"
squeue -h --states=all -o '%i|%k|%V|%S|%e' >"$WORK/squeue-times.txt"
"$PYTHON" "$HERE/overhead.py" "$WORK/squeue-times.txt" "$WORK/slurm/.snakemake/slurm_logs" || true
N_SUB=$(cut -d'|' -f1 "$WORK/squeue.txt" | sort -u | wc -l)
N_BAD=$(count -v '|COMPLETED|' <"$WORK/squeue.txt")
N_GROUPS=$(count '|rule_trials_simulate' <"$WORK/squeue.txt")
N_LONE=$(count '|rule_simulate' <"$WORK/squeue.txt")
log "$N_SUB SLURM jobs: $N_GROUPS group jobs of simulate ($STEP1_GROUPS in step 1, for $STEP1_TRIALS trials), $N_LONE lone simulate jobs"
cut -d'|' -f3- "$WORK/squeue.txt" | sed -E 's/_wildcards_[^|]*//' | sort | uniq -c \
    | awk -F'|' '{printf "    %-28s %s CPU, %s, %s\n", $1, $2, $3, $4}'
((N_BAD == 0)) || { cat "$WORK/squeue.txt"; fail "$N_BAD SLURM jobs did not complete"; }
# The `run:` rules other than simulate (gains, ip) went to SLURM one job per output, like any rule:
# inside the job, the job step's own snakemake runs the `run:` block (none ran on this, the submit
# host's, Snakemake process)
N_GAINS=$(count '|rule_gains_' <"$WORK/squeue.txt")
F_GAINS=$(find "$WORK/slurm/results/gains" -name '*.json' | wc -l)
N_IP=$(count '|rule_ip_wildcards' <"$WORK/squeue.txt")
F_IP=$(find "$WORK/slurm/results/ip" -name summary.parquet | wc -l)
log "run: jobs on SLURM: $N_GAINS gains jobs for $F_GAINS gains files, $N_IP ip jobs for $F_IP sets"
((N_GAINS == F_GAINS && N_IP == F_IP && F_GAINS > 0 && F_IP > 0)) \
    || fail "gains/ip jobs were not all submitted to SLURM ($N_GAINS/$F_GAINS gains, $N_IP/$F_IP ip)"

# ---------------------------------------------------------------- 4. the same target locally
log "local run: snakemake --configfile $CONFIG --cores 2 ${TARGETS[*]:-(default target)}"
T0=$(date +%s)
(cd "$WORK/local" && exec timeout --kill-after=60 "$TIMEOUT" snakemake --configfile "$CONFIG" --cores 2 "${TARGETS[@]}") \
    >"$WORK/local.log" 2>&1 &
wait_child $! || { tail -n 60 "$WORK/local.log"; fail "local snakemake failed"; }
LOCAL_SECONDS=$(($(date +%s) - T0))
log "local run finished in $LOCAL_SECONDS s"

"$PYTHON" "$HERE/compare.py" "$WORK/slurm/results" "$WORK/local/results" \
    --group-components "$GROUP_COMPONENTS" --packed-trials "$STEP1_TRIALS" \
    --packed-submissions "$STEP1_GROUPS" --lone-simulate "$N_LONE" \
    || fail "SLURM and local results differ, or the trials were not packed as configured"

STATUS=PASS
log "SLURM ${SLURM_SECONDS} s ($N_SUB jobs), local ${LOCAL_SECONDS} s"
