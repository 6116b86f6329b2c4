#!/usr/bin/env bash
# Distributed DENMPC as separate processes (one denmpc-agent per agent), runtime-formation's
# three agents:
#   1. loopback, through a router-mode session of denmpc-agent: the formation forms;
#   2. uav3 stops answering (SIGSTOP), then kill -9: the others hold it where it was
#      predicted (held=1 in their status) and remove it when its token goes (lease 3 s);
#      restarted, it rejoins;
#   3. network namespaces (needs root and iproute2): every agent and the router in a namespace
#      of its own on one bridge, 10 ms delay and 5 % loss on every agent's link (tc netem):
#      the formation still forms.
# Usage: processes.sh <dir with denmpc-agent> [loopback|kill|netns|all]
set -euo pipefail
BIN="$1/denmpc-agent"
WHAT="${2:-all}"
OUT=$(mktemp -d)
NS_TAG=""
cleanup_ns() {
  [ -n "$NS_TAG" ] || return 0
  for n in r a1 a2 a3; do ip netns del "${NS_TAG}$n" 2>/dev/null || true; done
  ip link del "${NS_TAG}br" 2>/dev/null || true
}
trap 'jobs -p | xargs -r kill 2>/dev/null || true; wait 2>/dev/null || true; cleanup_ns' EXIT
fail=0
check() { # name, condition (python expression over the summary fields), file
  if python3 - "$3" "$2" <<'EOF'
import re, sys
path, cond = sys.argv[1], sys.argv[2]
line = [l for l in open(path) if l.startswith("summary ")]
if not line:
    print("no summary in", path); sys.exit(1)
f = dict(kv.split("=", 1) for kv in line[-1].split()[1:])
num = lambda k: float(f[k])
ok = eval(cond)
sys.exit(0 if ok else 1)
EOF
  then echo "ok   $1"; else echo "FAIL $1 ($2): $(grep summary "$3" | tail -1)"; fail=1; fi
}
dist() { # two summary files -> final distance
  python3 - "$1" "$2" <<'EOF'
import sys, math
def pos(p):
    l = [l for l in open(p) if l.startswith("summary ")][-1]
    f = dict(kv.split("=", 1) for kv in l.split()[1:])
    return [float(f[k]) for k in "xyz"]
a, b = pos(sys.argv[1]), pos(sys.argv[2])
print(f"{math.dist(a, b):.4f}")
EOF
}
in_range() { python3 -c "import sys; v=float('$2'); sys.exit(0 if $3 <= v <= $4 else 1)" && echo "ok   $1 = $2" || { echo "FAIL $1 = $2 not in [$3, $4]"; fail=1; }; }

formation_checks() { # dir, label
  local dir="$1" label="$2" a b c
  for a in uav1 uav2 uav3; do
    for b in uav1 uav2 uav3; do
      [ "$a" = "$b" ] && continue
      if grep -q "^event agent=$a join $b" "$dir/$a.log"; then echo "ok   $label $a joined $b"; else echo "FAIL $label $a never joined $b"; fail=1; fi
    done
    # They start 1.2 m apart (uav1, uav2); collision avoidance (d_min 1.5) keeps them so.
    check "$label $a kept >= 1.15 m from every neighbour" "num('min_distance')>=1.15" "$dir/$a.log"
    check "$label $a rejected nothing" "num('rejected')==0" "$dir/$a.log"
  done
  # Central runtime-formation: 1.843 m between each pair of the three.
  for p in "uav1 uav2" "uav1 uav3" "uav2 uav3"; do
    read -r b c <<< "$p"
    in_range "$label $b-$c final distance [m]" "$(dist "$dir/$b.log" "$dir/$c.log")" 1.75 1.95
  done
}

port() { python3 -c "import socket; s=socket.socket(); s.bind(('127.0.0.1',0)); print(s.getsockname()[1])"; }

loopback() {
  D="$OUT/loopback"; mkdir -p "$D"
  local P; P=$(port)
  "$BIN" router --listen "tcp/127.0.0.1:$P" > "$D/router.log" 2>&1 &
  local R=$!
  sleep 0.5
  for a in uav1 uav2 uav3; do
    "$BIN" run --group loop --agent $a --mode client --connect "tcp/127.0.0.1:$P" --duration 15 > "$D/$a.log" 2>&1 &
  done
  wait $(jobs -p | grep -v "^$R$")
  kill $R 2>/dev/null || true
  formation_checks "$D" "loopback"
}

kill_restart() {
  D="$OUT/kill"; mkdir -p "$D"
  local P; P=$(port)
  "$BIN" router --listen "tcp/127.0.0.1:$P" > "$D/router.log" 2>&1 &
  local R=$!
  sleep 0.5
  local net=(--mode client --connect "tcp/127.0.0.1:$P" --lease-ms 3000)
  "$BIN" run --group kill --agent uav1 "${net[@]}" --duration 30 > "$D/uav1.log" 2>&1 & local A1=$!
  "$BIN" run --group kill --agent uav2 "${net[@]}" --duration 30 > "$D/uav2.log" 2>&1 & local A2=$!
  "$BIN" run --group kill --agent uav3 "${net[@]}" --duration 60 > "$D/uav3-first.log" 2>&1 & local A3=$!
  sleep 10
  # A crashed host: the process stops answering (SIGSTOP keeps its socket open, as a power
  # loss or a cut cable would, where kill -9 on this host lets the kernel close the socket
  # and the router drop the token at once); the others must hold it where it was last
  # predicted until its lease runs out, then remove it. Then it is killed and restarted.
  kill -STOP $A3
  sleep 5
  kill -9 $A3
  sleep 3
  "$BIN" run --group kill --agent uav3 "${net[@]}" --duration 10 > "$D/uav3.log" 2>&1 & local A3b=$!
  wait $A1 $A2 $A3b
  kill $R 2>/dev/null || true
  for a in uav1 uav2; do
    if grep -q "held=1" "$D/$a.log"; then echo "ok   $a held uav3 while stale"; else echo "FAIL $a never held uav3"; fail=1; fi
    if grep -q "leave uav3" "$D/$a.log"; then echo "ok   $a removed uav3 when its token went"; else echo "FAIL $a did not remove uav3"; fail=1; fi
    if [ "$(grep -c "join uav3" "$D/$a.log")" -ge 2 ]; then echo "ok   $a saw uav3 rejoin"; else echo "FAIL $a did not see uav3 rejoin"; fail=1; fi
    check "kill $a kept >= 1.15 m from every neighbour" "num('min_distance')>=1.15" "$D/$a.log"
  done
  for b in uav1 uav2; do
    if grep -q "^event agent=uav3 join $b" "$D/uav3.log"; then echo "ok   restarted uav3 joined $b"; else echo "FAIL restarted uav3 never joined $b"; fail=1; fi
  done
}

netns() {
  if ! command -v ip > /dev/null || ! command -v tc > /dev/null; then
    apt-get install -y -qq iproute2 > /dev/null
  fi
  D="$OUT/netns"; mkdir -p "$D"
  local tag="dn$$"
  NS_TAG="$tag"
  local names=(r a1 a2 a3)
  local impaired=""
  ip link add "${tag}br" type bridge
  ip link set "${tag}br" up
  local k=1
  for n in "${names[@]}"; do
    ip netns add "${tag}$n"
    ip link add "${tag}$n" type veth peer name "${tag}${n}p"
    ip link set "${tag}${n}p" master "${tag}br" up
    ip link set "${tag}$n" netns "${tag}$n"
    # Addresses inside the namespaces made here only.
    ip -n "${tag}$n" addr add "10.201.0.$k/24" dev "${tag}$n"
    ip -n "${tag}$n" link set "${tag}$n" up
    ip -n "${tag}$n" link set lo up
    if [ "$n" != r ]; then
      if tc -n "${tag}$n" qdisc add dev "${tag}$n" root netem delay 10ms loss 5% 2> /dev/null; then
        impaired="10 ms, 5 % loss"
      else
        impaired="no netem: this kernel has no sch_netem"
      fi
    fi
    k=$((k + 1))
  done
  local raddr; raddr=$(ip -n "${tag}r" -4 -o addr show dev "${tag}r" | awk '{print $4}' | cut -d/ -f1)
  echo "netns: router and agents in namespaces of their own ($impaired)"
  ip netns exec "${tag}r" "$BIN" router --listen "tcp/$raddr:7447" > "$D/router.log" 2>&1 &
  local R=$!
  sleep 0.5
  local i=1
  for a in uav1 uav2 uav3; do
    ip netns exec "${tag}a$i" "$BIN" run --group ns --agent $a --mode client --connect "tcp/$raddr:7447" --duration 20 > "$D/$a.log" 2>&1 &
    i=$((i + 1))
  done
  wait $(jobs -p | grep -v "^$R$")
  kill $R 2>/dev/null || true
  wait $R 2>/dev/null || true
  cleanup_ns
  formation_checks "$D" "netns ($impaired)"
}

case "$WHAT" in
  loopback) loopback ;;
  kill) kill_restart ;;
  netns) netns ;;
  all) loopback; kill_restart; netns ;;
esac
if [ $fail -ne 0 ]; then
  echo "logs in $OUT"
  for f in "$OUT"/*/*.log; do echo "== $f"; grep -E "^(summary|event|rejected)" "$f" | tail -20; done
  exit 1
fi
echo "processes: all checks passed"
