#!/usr/bin/env bash
# The example on ROS 1 topics, end to end: roscore, the simulated unicycles and the controller
# (`unicycle-ros sim`, `unicycle-ros controller`) as separate processes; targets sent with
# `rostopic pub`; a rospy node follows the poses and checks that both robots hold their start
# poses until then, reach their targets within 0.1 m (the simulation reaches 2.8 cm; over the
# wire the velocities are estimated from poses and the runs vary: 1.4-5.5 cm seen) and never
# come closer than 0.4 m. Needs Debian's ros-core and python3-rospy (CI's
# ROS block installs them first, in ros/scenarios/tests/e2e.sh).
# Known to fail rarely (1 of 19 runs seen): when both targets reach the controller in one
# control step after the hold, the robots can stop facing each other at the wall (a local
# optimum); `tests/held_start.rs` (ignored) reproduces it in-process.
#
# Usage: ros_check.sh PATH/TO/unicycle-ros
# Runs in a private network namespace with only loopback when `unshare -n` is allowed. Every
# wait is bounded; every process started here is stopped on exit.
set -euo pipefail

BIN=$(realpath "${1:?usage: ros_check.sh PATH/TO/unicycle-ros}")
if [[ -z "${UNICYCLE_INNER:-}" ]] && command -v ip >/dev/null && unshare -n true 2>/dev/null; then
    exec env UNICYCLE_INNER=1 unshare -n bash -c 'ip link set lo up && exec bash "$0" "$1"' "$0" "$BIN"
fi

WORK=$(mktemp -d /tmp/unicycle-ros.XXXXXX)
PIDS=()
cleanup() {
    local rc=$?
    for pid in "${PIDS[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    if [[ $rc -ne 0 ]]; then
        for f in "$WORK"/*.log; do echo "---- $(basename "$f")"; tail -n 20 "$f"; done
    fi
    rm -rf "$WORK"
    exit "$rc"
}
trap cleanup EXIT INT TERM

export ROS_MASTER_URI=http://127.0.0.1:11611 ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
export ROS_HOME="$WORK/home" ROS_LOG_DIR="$WORK/log" PYTHONUNBUFFERED=1
roscore -p 11611 >"$WORK/roscore.log" 2>&1 &
PIDS+=($!)
timeout 30 bash -c 'until rostopic list >/dev/null 2>&1; do sleep 0.2; done' \
    || { echo "unicycle-ros: the master did not come up"; exit 1; }
"$BIN" sim 120 >"$WORK/sim.log" 2>&1 &
PIDS+=($!)
"$BIN" controller 120 >"$WORK/controller.log" 2>&1 &
PIDS+=($!)

timeout 100 /usr/bin/python3 - <<'EOF'
import math, subprocess, sys, threading, time
import rospy
from geometry_msgs.msg import PoseStamped

TARGETS = {"r1": (4.0, 0.1), "r2": (0.0, -0.1)}
pose, lock = {}, threading.Lock()
closest = [math.inf]  # over the whole run, from the poses as they arrive

def on_pose(name):
    def cb(m):
        with lock:
            pose[name] = (m.pose.position.x, m.pose.position.y)
            if len(pose) == 2:
                (x1, y1), (x2, y2) = pose["r1"], pose["r2"]
                closest[0] = min(closest[0], math.hypot(x1 - x2, y1 - y2))
    return cb

rospy.init_node("unicycle_check", anonymous=True, disable_signals=True)
for n in TARGETS:
    rospy.Subscriber(f"/{n}/pose", PoseStamped, on_pose(n), queue_size=10)
t0 = time.monotonic()
while len(pose) < 2 and time.monotonic() - t0 < 20:
    time.sleep(0.1)
if len(pose) < 2:
    sys.exit("unicycle-ros: no poses from the simulated robots within 20 s")
time.sleep(2.0)
with lock:
    held = {n: round(math.hypot(pose[n][0] - t[0], pose[n][1] - t[1]), 3) for n, t in TARGETS.items()}
# Both targets at once (`rostopic pub -1` waits for the subscriber, then latches 3 s);
# r2 faces -x: its target yaw is pi (quaternion z = 1, w = 0).
t_pub = time.monotonic()
pubs = [subprocess.Popen(["rostopic", "pub", "-1", f"/{n}/desiredpose", "geometry_msgs/PoseStamped",
                          "{pose: {position: {x: %s, y: %s}, orientation: {%s}}}" % (*TARGETS[n], q)],
                         stdout=subprocess.DEVNULL)
        for n, q in (("r1", "w: 1.0"), ("r2", "z: 1.0, w: 0.0"))]
reached = None
while time.monotonic() - t_pub < 60:
    with lock:
        off = {n: math.hypot(pose[n][0] - t[0], pose[n][1] - t[1]) for n, t in TARGETS.items()}
    if max(off.values()) < 0.1:
        reached = time.monotonic() - t_pub
        break
    time.sleep(0.02)
for p in pubs:
    p.wait(timeout=20)
# Where they settle: 25 s after the targets (the simulation needs 20 s for 2.8 cm).
time.sleep(max(0.0, t_pub + 25 - time.monotonic()))
with lock:
    off = {n: math.hypot(pose[n][0] - t[0], pose[n][1] - t[1]) for n, t in TARGETS.items()}
print(f"unicycle-ros: holding their start poses before the targets ({held} m from them); "
      f"targets {'reached within 0.1 m %.1f s after publishing' % reached if reached else 'not reached'}; "
      f"offsets after 25 s {({n: round(v, 4) for n, v in off.items()})} m; closest approach {closest[0]:.3f} m")
rospy.signal_shutdown("done")
sys.exit(0 if reached is not None and closest[0] > 0.4 and min(held.values()) > 3.9 else 1)
EOF
