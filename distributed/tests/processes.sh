#!/usr/bin/env bash
# Distributed DENMPC as separate processes (one denmpc-agent per agent), runtime-formation's
# three agents:
#   1. loopback, through a router-mode session of denmpc-agent: the formation forms;
#   2. uav3 stops answering (SIGSTOP), then kill -9: the others hold it where it was
#      predicted (held=1 in their status) and remove it when its token goes (lease 3 s);
#      restarted, it rejoins;
#   3. network namespaces (needs root and iproute2): every agent and the router in a namespace
#      of its own on one bridge, 10 ms delay and 5 % loss on every agent's link (tc netem; where
#      the kernel has no netem, nftables loss and delay_proxy.py in the router's namespace):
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
    if grep -q "^start agent=$a" "$dir/$a.log"; then echo "ok   $label $a $(grep "^start agent=$a" "$dir/$a.log" | cut -d' ' -f3-)"; else echo "FAIL $label $a never started"; fail=1; fi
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

# --wait-for: every agent holds still until the other two have joined. uav1 and uav2 start
# inside each other's collision distance; one that moves before it knows the other (a late
# join under loss and delay) can push the pair into the collapsed formation of the soft
# avoidance cost, where they end 0.1 m apart.
others() { echo "--wait-for $(printf '%s\n' uav1 uav2 uav3 | grep -v "^$1$" | paste -sd,)"; }

port() { python3 -c "import socket; s=socket.socket(); s.bind(('127.0.0.1',0)); print(s.getsockname()[1])"; }

loopback() {
  D="$OUT/loopback"; mkdir -p "$D"
  local P; P=$(port)
  "$BIN" router --listen "tcp/127.0.0.1:$P" > "$D/router.log" 2>&1 &
  local R=$!
  sleep 0.5
  for a in uav1 uav2 uav3; do
    "$BIN" run --group loop --agent $a $(others $a) --mode client --connect "tcp/127.0.0.1:$P" --duration 15 > "$D/$a.log" 2>&1 &
  done
  wait $(jobs -p | grep -v "^$R$")
  # Waiting for an agent that never comes: exit status 1 after --wait-timeout, not moved.
  if "$BIN" run --group alone --agent uav1 --wait-for uav2 --wait-timeout 1 --mode client \
      --connect "tcp/127.0.0.1:$P" > "$D/alone.log" 2>&1; then
    echo "FAIL an agent waiting for a missing neighbour ran"; fail=1
  elif grep -q "uav2 did not join within --wait-timeout 1 s" "$D/alone.log"; then
    echo "ok   an agent waiting for a missing neighbour gave up: $(cat "$D/alone.log")"
  else
    echo "FAIL waiting for a missing neighbour: $(cat "$D/alone.log")"; fail=1
  fi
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
  "$BIN" run --group kill --agent uav1 $(others uav1) "${net[@]}" --duration 30 > "$D/uav1.log" 2>&1 & local A1=$!
  "$BIN" run --group kill --agent uav2 $(others uav2) "${net[@]}" --duration 30 > "$D/uav2.log" 2>&1 & local A2=$!
  "$BIN" run --group kill --agent uav3 $(others uav3) "${net[@]}" --duration 60 > "$D/uav3-first.log" 2>&1 & local A3=$!
  sleep 10
  # A crashed host: the process stops answering (SIGSTOP keeps its socket open, as a power
  # loss or a cut cable would, where kill -9 on this host lets the kernel close the socket
  # and the router drop the token at once); the others must hold it where it was last
  # predicted until its lease runs out, then remove it. Then it is killed and restarted.
  kill -STOP $A3
  sleep 5
  kill -9 $A3
  sleep 3
  "$BIN" run --group kill --agent uav3 $(others uav3) "${net[@]}" --duration 10 > "$D/uav3.log" 2>&1 & local A3b=$!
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
        impaired="10 ms, 5 % loss (tc netem on every agent's link)"
      else
        impaired=""
      fi
    fi
    k=$((k + 1))
  done
  local raddr; raddr=$(ip -n "${tag}r" -4 -o addr show dev "${tag}r" | awk '{print $4}' | cut -d/ -f1)
  local port=7447 P=""
  if [ -z "$impaired" ]; then
    # No sch_netem in this kernel: the same impairment of the agents' traffic to the router,
    # made in the router's namespace. Loss: nftables drops 5 % of the packets arriving from
    # the agents on the router's link (in flight, as netem's loss on the agents' egress).
    # Delay: every agent connects through delay_proxy.py, which holds what the agent sends
    # for 10 ms before passing it to the router (the router's replies pass undelayed).
    command -v nft > /dev/null || apt-get install -y -qq nftables > /dev/null
    ip netns exec "${tag}r" nft add table inet impair
    ip netns exec "${tag}r" nft add chain inet impair in '{ type filter hook input priority 0; policy accept; }'
    ip netns exec "${tag}r" nft add rule inet impair in iifname "${tag}r" numgen random mod 100 '<' 5 counter drop
    ip netns exec "${tag}r" python3 "$(dirname "$0")/delay_proxy.py" "$raddr" 7448 "$raddr" 7447 10 > "$D/proxy.log" 2>&1 &
    P=$!
    port=7448
    for _ in $(seq 100); do grep -q listening "$D/proxy.log" && break; sleep 0.1; done
    impaired="10 ms, 5 % loss (no sch_netem in this kernel: nftables loss and a delaying forwarder in the router's namespace)"
  fi
  echo "netns: router and agents in namespaces of their own, impaired: $impaired"
  ip netns exec "${tag}r" "$BIN" router --listen "tcp/$raddr:7447" > "$D/router.log" 2>&1 &
  local R=$!
  sleep 0.5
  local i=1
  for a in uav1 uav2 uav3; do
    ip netns exec "${tag}a$i" "$BIN" run --group ns --agent $a $(others $a) --mode client --connect "tcp/$raddr:$port" --duration 20 > "$D/$a.log" 2>&1 &
    i=$((i + 1))
  done
  wait $(jobs -p | grep -v -e "^$R$" -e "^$P$")
  if [ -n "$P" ]; then
    local dropped; dropped=$(ip netns exec "${tag}r" nft list chain inet impair in | grep -o 'packets [0-9]*' | awk '{print $2}')
    echo "netns: nftables dropped $dropped packets from the agents"
    if [ "${dropped:-0}" -gt 0 ]; then echo "ok   packets were lost on the agents' links"; else echo "FAIL no packet was dropped"; fail=1; fi
    sleep 0.5
    kill "$P" 2>/dev/null || true
    wait "$P" 2>/dev/null || true
    grep "^connection closed" "$D/proxy.log" | sed 's/^/netns: delay proxy: /'
    # Every chunk an agent sent was held at least the 10 ms asked for.
    if grep -q "^connection closed" "$D/proxy.log" && ! grep "^connection closed" "$D/proxy.log" | awk '{ if ($7 + 0 < 10.0) bad = 1 } END { exit !bad }'; then
      echo "ok   every chunk the agents sent was delayed >= 10 ms"
    else
      echo "FAIL the delay proxy did not delay every connection"; fail=1
    fi
  fi
  kill $R 2>/dev/null || true
  wait $R 2>/dev/null || true
  cleanup_ns
  formation_checks "$D" "netns (impaired)"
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
