#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for `sinew farm` and its tests (docs/farm.md).
#
#   scripts/slurm-local.sh start    start munged, slurmctld and slurmd (idempotent)
#   scripts/slurm-local.sh stop     stop them (the state directory is kept)
#   scripts/slurm-local.sh status   say what runs; exit 0 only when the node takes jobs
#
# Needs the Debian packages slurm-wlm and munge (scripts/setup.sh installs them) and root. It runs
# the daemons directly, without systemd, so it works in a container. Its configuration is
# generated under SINEW_SLURM_DIR (default /var/lib/sinew-slurm): one node with this machine's
# CPUs and memory, one partition `sinew`. /etc/slurm/slurm.conf links to it so that sbatch and
# squeue find it; a slurm.conf not written by this script is never replaced.
set -euo pipefail

state_dir=${SINEW_SLURM_DIR:-/var/lib/sinew-slurm}
conf=$state_dir/slurm.conf
etc_conf=/etc/slurm/slurm.conf
marker="# written by sinew scripts/slurm-local.sh"
node=$(hostname -s)

die() { echo "slurm-local: $*" >&2; exit 2; }

need_tools() {
  local missing=()
  for t in munged slurmctld slurmd sinfo scontrol; do
    command -v "$t" > /dev/null 2>&1 || [ -x "/usr/sbin/$t" ] || missing+=("$t")
  done
  if [ "${#missing[@]}" -gt 0 ]; then
    die "missing ${missing[*]}: install the Debian packages slurm-wlm and munge (apt-get install slurm-wlm munge, or bash scripts/setup.sh)"
  fi
  [ "$(id -u)" -eq 0 ] || die "run as root (it starts munged, slurmctld and slurmd)"
}

pid_alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2> /dev/null; }

node_ready() {
  local s
  s=$(sinfo -h -n "$node" -o %t 2> /dev/null | head -n1) || return 1
  case "$s" in idle* | mix* | alloc* | comp*) return 0 ;; *) return 1 ;; esac
}

write_conf() {
  local cpus mem_mb
  cpus=$(nproc)
  # RealMemory a little under the total so slurmd's own count (which excludes the kernel) is not
  # below it, which would drain the node.
  mem_mb=$(awk '/^MemTotal:/ {printf "%d", $2 / 1024 * 0.95}' /proc/meminfo)
  mkdir -p "$state_dir/ctld" "$state_dir/d"
  cat > "$conf.new" << EOF
$marker
ClusterName=sinew-local
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
# Requeued jobs wait for the credential lifetime before they start again (default 120 s).
AuthInfo=cred_expire=10
StateSaveLocation=$state_dir/ctld
SlurmdSpoolDir=$state_dir/d
SlurmctldPidFile=$state_dir/slurmctld.pid
SlurmdPidFile=$state_dir/slurmd.pid
SlurmctldLogFile=$state_dir/slurmctld.log
SlurmdLogFile=$state_dir/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
# No cgroups in a container: track processes by their parent, no task binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
# Schedule as soon as a job is submitted or ends (no backfill pass to wait for).
SchedulerType=sched/builtin
SchedulerParameters=batch_sched_delay=0
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
# No mail from jobs.
MailProg=/bin/true
# Finished jobs stay visible to squeue/scontrol for 10 minutes.
MinJobAge=600
KillWait=5
SlurmdTimeout=60
InactiveLimit=0
# A job that asks for no memory gets its CPUs' share, not the whole node.
DefMemPerCPU=$((mem_mb / cpus))
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=sinew Nodes=$node Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
  mv "$conf.new" "$conf"
  if [ -e "$etc_conf" ] && ! grep -qF "$marker" "$etc_conf" 2> /dev/null; then
    die "$etc_conf exists and was not written by this script; leaving it alone (a real cluster's?)"
  fi
  mkdir -p "$(dirname "$etc_conf")"
  ln -sfn "$conf" "$etc_conf"
}

start_munge() {
  if munge -n < /dev/null 2> /dev/null | unmunge > /dev/null 2>&1; then return 0; fi
  if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    if command -v mungekey > /dev/null 2>&1; then
      mungekey --create --keyfile=/etc/munge/munge.key
    else
      dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
    fi
  fi
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /etc/munge /etc/munge/munge.key /run/munge /var/log/munge /var/lib/munge
  chmod 0700 /etc/munge /var/log/munge /var/lib/munge
  chmod 0755 /run/munge
  chmod 0400 /etc/munge/munge.key
  rm -f /run/munge/munge.socket.2.lock
  runuser -u munge -- /usr/sbin/munged
  for _ in $(seq 1 50); do
    if munge -n < /dev/null 2> /dev/null | unmunge > /dev/null 2>&1; then return 0; fi
    sleep 0.1
  done
  die "munged did not start (see /var/log/munge/munged.log)"
}

start() {
  need_tools
  if pid_alive "$state_dir/slurmctld.pid" && pid_alive "$state_dir/slurmd.pid" && node_ready; then
    echo "slurm-local: already running (node $node, partition sinew; $conf)"
    return 0
  fi
  write_conf
  start_munge
  pid_alive "$state_dir/slurmctld.pid" || /usr/sbin/slurmctld -f "$conf"
  pid_alive "$state_dir/slurmd.pid" || /usr/sbin/slurmd -f "$conf" -N "$node"
  for _ in $(seq 1 150); do
    if node_ready; then
      echo "slurm-local: running (node $node, $(nproc) CPUs, partition sinew; $conf, logs in $state_dir)"
      return 0
    fi
    # A node left down or drained by an earlier run comes back here.
    case "$(sinfo -h -n "$node" -o %t 2> /dev/null | head -n1)" in
      down* | drain*) scontrol update nodename="$node" state=resume > /dev/null 2>&1 || true ;;
    esac
    sleep 0.2
  done
  sinfo -N -l >&2 || true
  tail -n 20 "$state_dir/slurmctld.log" "$state_dir/slurmd.log" >&2 2> /dev/null || true
  die "the node did not come up within 30 s (logs above)"
}

stop_pid() {  # name pidfile
  local pid
  pid_alive "$2" || return 0
  pid=$(cat "$2")
  kill "$pid" 2> /dev/null || true
  for _ in $(seq 1 100); do
    kill -0 "$pid" 2> /dev/null || return 0
    sleep 0.1
  done
  echo "slurm-local: $1 ($pid) did not stop; killing it" >&2
  kill -9 "$pid" 2> /dev/null || true
}

stop() {
  stop_pid slurmd "$state_dir/slurmd.pid"
  stop_pid slurmctld "$state_dir/slurmctld.pid"
  # munged stays: other tools on the machine may use it, and a later start reuses it.
  echo "slurm-local: stopped (state kept in $state_dir)"
}

status() {
  if pid_alive "$state_dir/slurmctld.pid" && pid_alive "$state_dir/slurmd.pid" && node_ready; then
    echo "slurm-local: running (node $node, partition sinew)"
    sinfo
    return 0
  fi
  echo "slurm-local: not running"
  return 1
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
