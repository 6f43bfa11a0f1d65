#!/usr/bin/env bash
# Fault soak: trains on the farm while, for $LIMIT seconds (default 300), workers are
# SIGKILLed, SIGSTOPped and SIGCONTed at random and the coordinator is Ctrl-Z'd
# (SIGSTOP, then SIGCONT); the run's disk fills up once and is freed; a run that ends
# early is resumed. After the faults stop, the run is resumed to its end. The policy
# must equal an undisturbed run's, bit for bit, and nothing may be left in /dev/shm or
# the run roots.
# Needs root (it mounts a small tmpfs). Usage: benches/soak.sh [path/to/pegasus]
set -u
P=${1:-target/release/pegasus}
LIMIT=${LIMIT:-300}
work=$(mktemp -d)
disk="$work/disk"
ARGS=(train --env pendulum --optimizer cmaes --scenarios 3000 --seed 21 --horizon 200
      --budget 10000 --heldout-scenarios 100 --backend farm --workers 2 --stall-timeout 1)

"$P" "${ARGS[@]}" --out "$work/whole" --json > /dev/null || { echo "undisturbed run failed"; exit 1; }
mkdir -p "$disk" && mount -t tmpfs -o size=512k tmpfs "$disk" || { echo "cannot mount a tmpfs"; exit 1; }
trap 'umount "$disk" 2>/dev/null; rm -rf "$work"' EXIT
head -c $((480 * 1024)) /dev/zero > "$disk/filler"   # the run fills the rest after ~80 batches

declare -A injected=([worker_kill]=0 [worker_stop]=0 [coordinator_ctrl_z]=0 [disk_full]=0)
runs=0; early_ends=0; start=$SECONDS; coordinators=()
while (( runs < 100 )); do
  resume=(); [ -f "$disk/run/checkpoint.bin" ] && resume=(--resume)
  "$P" "${ARGS[@]}" --out "$disk/run" "${resume[@]}" --json > "$work/out.json" 2> "$work/err" &
  coordinator=$!; coordinators+=("$coordinator"); runs=$((runs + 1))
  while kill -0 "$coordinator" 2>/dev/null && (( SECONDS - start < LIMIT )); do
    sleep "0.$((RANDOM % 8 + 2))"
    workers=($(pgrep -P "$coordinator")); (( ${#workers[@]} )) || continue
    victim=${workers[$((RANDOM % ${#workers[@]}))]}
    case $((RANDOM % 3)) in
      0) kill -KILL "$victim" 2>/dev/null && injected[worker_kill]=$((injected[worker_kill] + 1)) ;;
      1) kill -STOP "$victim" 2>/dev/null && injected[worker_stop]=$((injected[worker_stop] + 1))
         sleep "0.$((RANDOM % 9 + 1))"; kill -CONT "$victim" 2>/dev/null ;;
      2) kill -STOP "$coordinator" 2>/dev/null && injected[coordinator_ctrl_z]=$((injected[coordinator_ctrl_z] + 1))
         sleep 0.3; kill -CONT "$coordinator" 2>/dev/null ;;
    esac
  done
  if wait "$coordinator"; then break; fi
  early_ends=$((early_ends + 1))
  echo "run $runs ended early: $(head -c 200 "$work/err")"
  if grep -q "No space left on device" "$work/err" && [ -f "$disk/filler" ]; then
    rm "$disk/filler"; injected[disk_full]=1
  fi
done

same=no
cmp -s "$disk/run/policy.json" "$work/whole/policy.json" && same=yes
left=0
for pid in "${coordinators[@]}"; do
  left=$((left + $(ls /dev/shm /tmp/pegasus-farm 2>/dev/null | grep -c "^pgf${pid}x")))
done
total=$(( injected[worker_kill] + injected[worker_stop] + injected[coordinator_ctrl_z] + injected[disk_full] ))
echo "faults injected: $total (worker SIGKILL ${injected[worker_kill]}, worker SIGSTOP/SIGCONT ${injected[worker_stop]}, coordinator Ctrl-Z ${injected[coordinator_ctrl_z]}, disk full ${injected[disk_full]})"
echo "runs: $runs ($early_ends ended early and were resumed); seconds: $((SECONDS - start))"
echo "final policy equal to the undisturbed run's, bit for bit: $same; files left in /dev/shm and run roots: $left"
[ "$same" = yes ] && [ "$left" = 0 ]
