#!/usr/bin/env python3
"""Drives and checks a running denmpc-ros controller and denmpc-ros-sim (scenario `formation`)
through a ROS 1 master: targets and events are sent with `rostopic pub`, messages are read by
this rospy node and by `rostopic echo`. Every wait is bounded. Prints each check with its
measured value and bound, and a closing line `e2e: N passed, M failed`.
"""

import argparse
import math
import os
import signal
import subprocess
import sys
import threading
import time

import rospy
import yaml
from geometry_msgs.msg import PoseStamped, Twist
from std_msgs.msg import Float32, String

AGENTS = ["uav1", "uav2", "uav3"]
TARGETS = {"uav1": (1.0, -1.5, 2.5), "uav2": (-1.0, 1.5, 1.5)}
DT = 0.01  # the formation scenario's control interval


class State:
    def __init__(self):
        self.lock = threading.Lock()
        self.pose = {}
        self.cmd = {a: [] for a in AGENTS}  # (receive time, (ux, uy, uz, uw))
        self.ctime = []  # (receive time, seconds)
        self.status = {}
        self.status_count = 0
        self.log = []


S = State()
RESULTS = []


def check(name, ok, measured, bound):
    RESULTS.append(ok)
    print(f"{'ok  ' if ok else 'FAIL'} {name}: {measured} (bound {bound})", flush=True)
    return ok


def on_pose(agent):
    def cb(m):
        p = m.pose.position
        with S.lock:
            S.pose[agent] = (time.monotonic(), (p.x, p.y, p.z))
    return cb


def on_cmd(agent):
    def cb(m):
        with S.lock:
            S.cmd[agent].append((time.monotonic(), (m.linear.x, m.linear.y, m.linear.z, m.angular.z)))
    return cb


def on_status(m):
    kv = dict(w.split("=", 1) for w in m.data.split() if "=" in w)
    with S.lock:
        S.status = kv
        S.status_count += 1


def on_ctime(m):
    with S.lock:
        S.ctime.append((time.monotonic(), m.data))


def on_log(m):
    with S.lock:
        S.log.append(m.data)


def wait_for(pred, timeout, step=0.05):
    """Polls `pred` until it is true or `timeout` seconds have passed; returns the time taken
    or None."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        with S.lock:
            if pred():
                return time.monotonic() - t0
        time.sleep(step)
    return None


def dist(a, p):
    q = S.pose.get(a, (0, (math.nan,) * 3))[1]
    return math.sqrt(sum((q[i] - p[i]) ** 2 for i in range(3)))


def agents_in_status():
    return S.status.get("agents", "")


def rostopic_pub(topic, typ, value, extra=()):
    """`rostopic pub -1` (publishes once, waits for subscribers, then exits)."""
    return subprocess.Popen(
        ["rostopic", "pub", "-1", *extra, topic, typ, value],
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def pub_all(*procs):
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            check("rostopic pub finished", False, "timed out", "20 s")


def pose_yaml(x, y, z, extra_header=""):
    return ("{header: {%s}, pose: {position: {x: %s, y: %s, z: %s}, orientation: {w: 1.0}}}"
            % (extra_header, x, y, z))


def echo(topic, n):
    out = subprocess.run(["rostopic", "echo", "-n", str(n), topic], capture_output=True,
                         text=True, timeout=20).stdout
    return [d for d in yaml.safe_load_all(out.replace("---", "\n---\n")) if d]


def log_has(text):
    return any(text in line for line in S.log)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim-pid", type=int, required=True)
    ap.add_argument("--controller-pid", type=int, required=True)
    ap.add_argument("--controller-log", required=True)
    args = ap.parse_args()

    rospy.init_node("e2e_check", anonymous=True, disable_signals=True)
    for a in AGENTS:
        rospy.Subscriber(f"/{a}/pose", PoseStamped, on_pose(a), queue_size=10)
        rospy.Subscriber(f"/{a}/cmd_vel", Twist, on_cmd(a), queue_size=50)
    rospy.Subscriber("/denmpc/status", String, on_status, queue_size=10)
    rospy.Subscriber("/denmpc/computation_time", Float32, on_ctime, queue_size=50)
    rospy.Subscriber("/denmpc/log", String, on_log, queue_size=100)

    # ---- start-up -------------------------------------------------------------------------
    t = wait_for(lambda: agents_in_status() == "uav1,uav2"
                 and S.status.get("status") in ("converged", "max_iterations")
                 and all(a in S.pose for a in AGENTS), 30)
    if not check("controller solving for uav1,uav2 with all poses seen", t is not None,
                 f"after {t:.2f} s" if t is not None else "not within 30 s", "30 s"):
        return
    types = {tp: subprocess.run(["rostopic", "type", tp], capture_output=True, text=True,
                                timeout=10).stdout.strip()
             for tp in ["/uav1/cmd_vel", "/uav1/pose", "/denmpc/computation_time", "/denmpc/status"]}
    check("topic types", types == {"/uav1/cmd_vel": "geometry_msgs/Twist",
                                   "/uav1/pose": "geometry_msgs/PoseStamped",
                                   "/denmpc/computation_time": "std_msgs/Float32",
                                   "/denmpc/status": "std_msgs/String"}, types, "as documented")

    # ---- convergence to targets sent with rostopic pub --------------------------------------
    with S.lock:
        start = {a: dist(a, TARGETS[a]) for a in TARGETS}
    t_pub = time.monotonic()
    pub_all(*(rostopic_pub(f"/{a}/desiredpose", "geometry_msgs/PoseStamped", pose_yaml(*p))
              for a, p in TARGETS.items()))
    reach = {}
    for tol in (0.1, 0.05):
        t = wait_for(lambda: all(dist(a, p) < tol for a, p in TARGETS.items()), 60)
        reach[tol] = None if t is None else time.monotonic() - t_pub
    time.sleep(2.0)
    with S.lock:
        final = {a: dist(a, p) for a, p in TARGETS.items()}
        u_end = max(max(abs(v) for v in S.cmd[a][-1][1]) for a in TARGETS)
    check("targets received (controller log)", log_has("/uav1/desiredpose: target (1.000, -1.500, 2.500)"),
          "logged", "logged")
    check("uav1, uav2 within 0.05 m of their targets",
          reach[0.05] is not None and max(final.values()) < 0.05,
          "start %s m; within 0.1 m after %s s, 0.05 m after %s s; final %s m" % (
              {a: round(v, 3) for a, v in start.items()},
              None if reach[0.1] is None else round(reach[0.1], 1),
              None if reach[0.05] is None else round(reach[0.05], 1),
              {a: round(v, 4) for a, v in final.items()}), "0.05 m within 60 s")
    check("commands settle at the target", u_end < 0.05, f"max |u| {u_end:.4f}", "< 0.05")

    # ---- independent clients: rostopic echo and rates ---------------------------------------
    cmds = echo("/uav1/cmd_vel", 5)
    well = len(cmds) == 5 and all(
        all(math.isfinite(float(m[g][c])) and abs(float(m[g][c])) <= 1.2
            for g in ("linear", "angular") for c in "xyz") for m in cmds)
    check("rostopic echo /uav1/cmd_vel: 5 well-formed Twist messages", well,
          f"{len(cmds)} messages, first {cmds[0] if cmds else None}", "finite, |u| <= 1.2")
    cts = echo("/denmpc/computation_time", 5)
    vals = [float(m["data"]) for m in cts]
    check("rostopic echo /denmpc/computation_time: 5 well-formed values",
          len(vals) == 5 and all(0 < v < 2 * DT for v in vals), [f"{v * 1e3:.3f} ms" for v in vals],
          f"(0, {DT * 2e3:.0f} ms)")
    with S.lock:
        now = time.monotonic()
        rate = {a: sum(1 for (tr, _) in S.cmd[a] if now - tr < 2.0) / 2.0 for a in TARGETS}
        ct = [v for (tr, v) in S.ctime if now - tr < 2.0]
    check("cmd_vel rate per agent (rospy)", all(60 <= r <= 110 for r in rate.values()),
          f"{rate} Hz", "60-110 Hz (one per 10 ms update)")
    # A debug build on a shared 2-core machine that also runs roscore, the simulator and this
    # script: the mean must be well inside the interval, and late updates (longer than one
    # interval: an overrun, usually the OS descheduling the process) must stay rare. A single
    # maximum is not asserted: one descheduling is not the controller's doing.
    mean_ct = sum(ct) / max(len(ct), 1)
    late = sum(1 for v in ct if v > DT)
    check("computation time (rospy, last 2 s)", ct and mean_ct < DT / 4 and late <= 0.02 * len(ct),
          f"mean {1e3 * mean_ct:.3f} ms, max {1e3 * max(ct or [0]):.3f} ms, "
          f"{late} of {len(ct)} over {DT * 1e3:.0f} ms",
          f"mean < {DT * 250:.1f} ms, at most 2 % over {DT * 1e3:.0f} ms")

    # ---- add uav3 by a Bool event, its coupling acts, remove it ------------------------------
    t_add = time.monotonic()
    pub_all(rostopic_pub("/denmpc/active/uav3", "std_msgs/Bool", "data: true"))
    t = wait_for(lambda: agents_in_status() == "uav1,uav2,uav3", 10)
    check("uav3 added by /denmpc/active/uav3 true", t is not None,
          f"status lists it {time.monotonic() - t_add:.2f} s after the publish started"
          if t is not None else "not listed", "10 s")
    check("uav3 came with its couplings", log_has("add coupling collision_avoidance/uav1/uav3")
          and log_has("add coupling collision_avoidance/uav2/uav3"), "both logged", "logged")
    with S.lock:
        p3_start = S.pose["uav3"][1]
    # uav3 is sent onto uav1's target: only the collision-avoidance coupling keeps them apart.
    t_tgt = time.monotonic()
    pub_all(rostopic_pub("/uav3/desiredpose", "geometry_msgs/PoseStamped", pose_yaml(*TARGETS["uav1"])))
    dmin = math.inf
    while time.monotonic() - t_tgt < 20:
        with S.lock:
            p1, p3 = S.pose["uav1"][1], S.pose["uav3"][1]
        dmin = min(dmin, math.dist(p1, p3))
        time.sleep(0.05)
    with S.lock:
        moved = math.dist(p3_start, S.pose["uav3"][1])
        d13 = math.dist(S.pose["uav1"][1], S.pose["uav3"][1])
        pushed = dist("uav1", TARGETS["uav1"])
        n3 = len(S.cmd["uav3"])
    check("uav3 is controlled (cmd_vel published, moved towards its target)", n3 > 500 and moved > 1.0,
          f"{n3} commands, moved {moved:.2f} m", "> 500 commands, > 1 m")
    check("collision avoidance keeps uav3 off uav1 (same target)", dmin > 0.8,
          f"min distance {dmin:.3f} m, after 20 s {d13:.3f} m; uav1 pushed {pushed:.3f} m off its target",
          "> 0.8 m (0 without the coupling)")

    t_rm = time.monotonic()
    pub_all(rostopic_pub("/denmpc/active/uav3", "std_msgs/Bool", "data: false"))
    t = wait_for(lambda: agents_in_status() == "uav1,uav2", 10)
    check("uav3 removed by /denmpc/active/uav3 false", t is not None,
          f"{time.monotonic() - t_rm:.2f} s" if t is not None else "still listed", "10 s")
    time.sleep(1.0)
    with S.lock:
        last = S.cmd["uav3"][-1]
    check("uav3 got one zero command on leaving, then none", max(abs(v) for v in last[1]) == 0.0
          and time.monotonic() - last[0] > 0.5, f"last {last[1]}, {time.monotonic() - last[0]:.2f} s ago",
          "zero, > 0.5 s ago")
    t = wait_for(lambda: dist("uav1", TARGETS["uav1"]) < 0.05, 40)
    check("uav1 back at its target once the coupling is gone", t is not None,
          f"after {t:.1f} s" if t is not None else f"{dist('uav1', TARGETS['uav1']):.3f} m off",
          "0.05 m within 40 s")

    # ---- bad input on the wire --------------------------------------------------------------
    with S.lock:
        count0, ev_ref0 = S.status_count, int(S.status.get("events_refused", "0"))
    pub_all(
        rostopic_pub("/uav1/pose", "geometry_msgs/PoseStamped", pose_yaml(".nan", 0, 2, "stamp: now"), ["-s"]),
        rostopic_pub("/uav1/pose", "geometry_msgs/PoseStamped",
                     pose_yaml(5, 5, 5, "stamp: {secs: 1000, nsecs: 0}")),
        rostopic_pub("/uav2/desiredpose", "geometry_msgs/PoseStamped", pose_yaml(".nan", 0, 2)),
        rostopic_pub("/denmpc/event", "std_msgs/String", "data: 'add ghost'"),
        rostopic_pub("/denmpc/active/uav3", "std_msgs/Bool", "data: false"),
    )
    t = wait_for(lambda: log_has("pose rejected: non-finite")
                 and log_has("pose rejected: stamp 1000.000000000 not after")
                 and log_has("target rejected: non-finite")
                 and log_has("event refused: `add ghost`: unknown component `ghost`")
                 and log_has("event refused: remove"), 10)
    check("bad input reported (NaN pose, old stamp, NaN target, unknown agent, inactive agent)",
          t is not None, "all five in /denmpc/log" if t is not None else
          [line for line in S.log if "rejected" in line or "refused" in line][-6:], "10 s")
    time.sleep(1.0)
    with S.lock:
        st, count = dict(S.status), S.status_count
    rejected = dict(x.split(":") for x in st.get("rejected", "-").split(",") if ":" in x)
    check("status counts them", int(rejected.get("uav1", 0)) >= 2
          and int(st.get("events_refused", 0)) >= ev_ref0 + 1,
          f"rejected={st.get('rejected')} events_refused={st.get('events_refused')}",
          "uav1 >= 2, events_refused + 1")
    alive = subprocess.run(["kill", "-0", str(args.controller_pid)]).returncode == 0
    check("controller keeps running and solving", alive and count > count0 + 50
          and st.get("status") in ("converged", "max_iterations")
          and dist("uav1", TARGETS["uav1"]) < 0.05,
          f"alive {alive}, {count - count0} status messages, status {st.get('status')}, "
          f"uav1 {dist('uav1', TARGETS['uav1']):.4f} m off", "running, converged, < 0.05 m")

    # ---- measurement timeout and resumption -------------------------------------------------
    with S.lock:
        inits0 = int(S.status.get("inits", "0"))
    os.kill(args.sim_pid, signal.SIGSTOP)
    t_stop = time.monotonic()
    try:
        t = wait_for(lambda: S.status.get("timeout") == "uav1,uav2", 3)
        check("poses stop: timeout flagged", t is not None,
              f"after {t:.2f} s" if t is not None else S.status.get("timeout"), "stale 0.1 s, timeout 0.5 s")
        time.sleep(0.3)
        with S.lock:
            zero = all(max(abs(v) for v in S.cmd[a][-1][1]) == 0.0 for a in TARGETS)
        check("safe command (zero velocity) while timed out", zero, "zero" if zero else "non-zero", "zero")
    finally:
        while time.monotonic() - t_stop < 1.5:
            time.sleep(0.05)
        os.kill(args.sim_pid, signal.SIGCONT)
    t = wait_for(lambda: S.status.get("timeout") == "-" and log_has("control resumed"), 5)
    with S.lock:
        inits = int(S.status.get("inits", "0"))
    check("poses back: control resumed (solver re-initialised)", t is not None and inits > inits0,
          f"after {t:.2f} s, inits {inits0} -> {inits}" if t is not None else "not resumed", "5 s")
    time.sleep(3.0)
    with S.lock:
        d = max(dist(a, p) for a, p in TARGETS.items())
    check("agents still at their targets after the outage", d < 0.1, f"{d:.4f} m", "< 0.1 m")


if __name__ == "__main__":
    t0 = time.monotonic()
    try:
        main()
    except Exception as e:  # a crash is a failed check, reported with what was seen
        check("checker ran", False, repr(e), "no exception")
    finally:
        rospy.signal_shutdown("done")
    failed = RESULTS.count(False)
    print(f"e2e: checks took {time.monotonic() - t0:.1f} s", flush=True)
    print(f"e2e: {len(RESULTS) - failed} passed, {failed} failed", flush=True)
    sys.exit(1 if failed or not RESULTS else 0)
