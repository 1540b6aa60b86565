#!/bin/sh
# Zenoh's ping-pong and the bridge hop in one run, over a veth pair between two network
# namespaces (as root). From the repository, after
#   cargo build --release -p engram-bridge --example across
# run `nodes/bridge/examples/across.sh [rounds] [round trips]` (default 3 rounds of 5000).
# Each round runs, one after the other: Zenoh's ping-pong with and without express, the
# bridge as shipped (its waits yield, Zenoh batching), the bridge blocking (as before issue
# 24), and the bridge with express. Leaves no namespace behind.
set -eu
ROUNDS=${1:-3}
N=${2:-5000}
X=${CARGO_TARGET_DIR:-target}/release/examples/across
EP=tcp/10.233.0.1:7450
cleanup() { ip netns del acp 2>/dev/null || true; ip netns del aci 2>/dev/null || true; }
trap cleanup EXIT
cleanup
ip netns add acp; ip netns add aci
ip link add veacp type veth peer name veaci
ip link set veacp netns acp; ip link set veaci netns aci
ip -n acp addr add 10.233.0.1/24 dev veacp; ip -n aci addr add 10.233.0.2/24 dev veaci
for n in acp aci; do ip -n $n link set lo up; done
ip -n acp link set veacp up; ip -n aci link set veaci up

pair() { # <label> <zenoh|bridge> [env assignments]
  label=$1; kind=$2; shift 2
  env "$@" ip netns exec acp "$X" "$kind-pong" "$EP" "$N" 2>/dev/null &
  pong=$!
  printf '%-36s ' "$label:"
  env "$@" ip netns exec aci "$X" "$kind-ping" "$EP" "$N" 2>/dev/null
  wait $pong
}
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
for r in $(seq "$ROUNDS"); do
  echo "round $r"
  pair "zenoh ping-pong, express" zenoh
  pair "zenoh ping-pong, batching" zenoh ACROSS_EXPRESS=0
  pair "bridge, yield + batching (shipped)" bridge
  pair "bridge, block + batching (before)" bridge ACROSS_BRIDGE_YIELD_US=0
  pair "bridge, yield + express" bridge ACROSS_EXPRESS=1
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
