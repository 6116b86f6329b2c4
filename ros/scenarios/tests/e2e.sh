#!/usr/bin/env bash
# End-to-end test of denmpc-ros against a real ROS 1 master (Debian's ros-core), all on
# loopback: roscore, the simulated robots (denmpc-ros-sim) and the controller (denmpc-ros) as
# separate processes; e2e_check.py (rospy, plus rostopic pub/echo) drives and checks them.
#
# Usage: e2e.sh BIN_DIR   (the directory holding denmpc-ros and denmpc-ros-sim)
# Installs the ROS packages with apt-get when roscore or rospy is missing (CI runs as root).
# Runs in a private network namespace with only loopback when `unshare -n` is allowed.
# Every wait is bounded; every process started here is stopped on exit.
set -euo pipefail

BIN_DIR=$(cd "${1:?usage: e2e.sh BIN_DIR}" && pwd)
HERE=$(cd "$(dirname "$0")" && pwd)

# Debian's rospy lives in Debian's Python, which need not be the first python3 on PATH.
PY=/usr/bin/python3
if [[ -z "${DENMPC_E2E_INNER:-}" ]]; then
    if ! command -v roscore >/dev/null || ! command -v rostopic >/dev/null \
        || ! "$PY" -c 'import rospy, yaml, std_msgs.msg, geometry_msgs.msg' 2>/dev/null; then
        echo "e2e: installing Debian's ROS 1 (ros-core, python3-rospy, message packages)"
        export DEBIAN_FRONTEND=noninteractive
        timeout 300 apt-get update -qq
        timeout 600 apt-get install -y -qq --no-install-recommends \
            ros-core python3-rospy python3-std-msgs python3-geometry-msgs \
            python3-yaml >/dev/null
    fi
    # Loopback only: a network namespace of our own with just `lo`, if we may make one.
    if command -v ip >/dev/null && unshare -n true 2>/dev/null; then
        exec env DENMPC_E2E_INNER=netns unshare -n bash -c \
            'ip link set lo up && exec bash "$0" "$1"' "$0" "$BIN_DIR"
    fi
    export DENMPC_E2E_INNER=host
fi

WORK=$(mktemp -d /tmp/denmpc-e2e.XXXXXX)
PIDS=()
cleanup() {
    local rc=$?
    for pid in "${PIDS[@]}"; do
        kill -INT "$pid" 2>/dev/null || true
    done
    for pid in "${PIDS[@]}"; do
        # Bounded: SIGKILL after 5 s.
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    if [[ $rc -ne 0 ]]; then
        for f in "$WORK"/*.log; do
            echo "---- $(basename "$f") (last 40 lines)"
            tail -n 40 "$f"
        done
    fi
    rm -rf "$WORK"
    exit "$rc"
}
trap cleanup EXIT INT TERM

PORT=11411
export ROS_MASTER_URI="http://127.0.0.1:$PORT" ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
export ROS_HOME="$WORK/ros_home" ROS_LOG_DIR="$WORK/ros_log" PYTHONUNBUFFERED=1
echo "e2e: network ${DENMPC_E2E_INNER} ($(ip -brief addr 2>/dev/null | awk '{print $1}' | xargs)), master $ROS_MASTER_URI"

T0=$(date +%s%N)
elapsed() { echo "$(( ($(date +%s%N) - T0) / 1000000 )) ms"; }
roscore -p "$PORT" >"$WORK/roscore.log" 2>&1 &
PIDS+=($!)
timeout 30 bash -c 'until rostopic list >/dev/null 2>&1; do sleep 0.2; done' \
    || { echo "e2e: the master did not come up"; exit 1; }
echo "e2e: master up after $(elapsed)"

"$BIN_DIR/denmpc-ros-sim" --scenario formation --duration 300 >"$WORK/sim.log" 2>&1 &
SIM=$!
PIDS+=("$SIM")
"$BIN_DIR/denmpc-ros" --scenario formation --duration 300 >"$WORK/controller.log" 2>&1 &
CTL=$!
PIDS+=("$CTL")

timeout 240 "$PY" "$HERE/e2e_check.py" --sim-pid "$SIM" --controller-pid "$CTL" \
    --controller-log "$WORK/controller.log" 2>&1 | tee "$WORK/check.log"
status=${PIPESTATUS[0]}
if [[ $status -ne 0 ]]; then
    echo "e2e: checker failed (exit $status)"
    exit 1
fi

# A clean stop on SIGINT: the controller leaves the loop, unregisters and reports.
kill -INT "$CTL"
timeout 10 tail --pid="$CTL" -f /dev/null || { echo "e2e: controller did not stop on SIGINT"; exit 1; }
wait "$CTL" && ctl_rc=0 || ctl_rc=$?
grep -E "^denmpc-ros: stopped after" "$WORK/controller.log" || true
if [[ $ctl_rc -ne 0 ]]; then
    echo "e2e: controller exited with $ctl_rc"
    exit 1
fi
echo "e2e: controller exited cleanly; master, robots, controller and checks took $(elapsed)"
