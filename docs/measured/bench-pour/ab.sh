#!/bin/bash
# A/B of two heapseg binaries on the same pour, run by run alternating (the host is
# shared and its speed drifts by 20-40 % within minutes, so only interleaved pairs
# compare). Prints each pair's wall times, the ratio A/B of their times per particle-step
# (runs that stop on a settle criterion may stop at different times) and the native stage
# times (metrics.json), then the median ratio.
# Usage: A=old-binary B=new-binary [THREADS=2] [REPS=6] [DURATION=0.8] [SCENE=bench-pour]
#        [EXTRA="--set key=value ..."] ab.sh
# DURATION=scene runs the scene as it is (its own duration, feed and settle criterion).
set -e
THREADS=${THREADS:-2}; REPS=${REPS:-6}; DURATION=${DURATION:-0.8}; SCENE=${SCENE:-bench-pour}
T=$(mktemp -d)
ratios=()
for r in $(seq "$REPS"); do
  # ABBA: the first run of a pair is slower on this host (an A/A test of one binary gave a
  # median "A/B" of 1.10 in 6 pairs with A always first), so the order alternates.
  order="A B"; [ $((r % 2)) -eq 0 ] && order="B A"
  for b in $order; do
    if [ "$DURATION" = scene ]; then span=(); else
      span=(--set run.duration="$DURATION" --set feed.stop="$DURATION"); fi
    # shellcheck disable=SC2086
    /usr/bin/time -o "$T/t$b" -f "%e" "${!b}" run "$SCENE" "${span[@]}" $EXTRA \
      --no-vtk --threads "$THREADS" --out "$T/$b" >/dev/null 2>&1
  done
  cmp -s "$T/A/final.csv" "$T/B/final.csv" && same=same || same=DIFFERENT
  # per particle-step: a run that stops on the settle criterion may stop at another time
  ps() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(d['steps'], '%.4f' % d['sim_time_s'])" "$1/metrics.json"; }
  read -r nA simA <<< "$(ps "$T/A")"; read -r nB simB <<< "$(ps "$T/B")"
  ratio=$(python3 -c "import json,sys; a,b=(json.load(open(f'{sys.argv[1]}/{x}/metrics.json')) for x in 'AB'); print('%.3f' % (b['particle_steps_per_s'] / a['particle_steps_per_s']))" "$T")
  ratios+=("$ratio")
  st() { python3 -c "import json,sys; e=json.load(open(sys.argv[1]))['extra']; s=e['stage_times']; print(' '.join('%s %.2f' % (k[:-2], v) for k, v in s.items() if v > 0.1), 'rebuilds', e['rebuilds'])" "$1/metrics.json"; }
  echo "pair $r ($THREADS threads, $order): A $(cat "$T/tA") s ($nA steps to t = $simA s), B $(cat "$T/tB") s ($nB steps to t = $simB s), time per particle-step A/B $ratio, final.csv $same; stages A: $(st "$T/A"); B: $(st "$T/B")"
done
printf '%s\n' "${ratios[@]}" | sort -n | awk '{a[NR]=$1} END {m=(NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2; printf "median A/B (time per particle-step) %.3f (min %.3f, max %.3f) over %d pairs\n", m, a[1], a[NR], NR}'
rm -rf "$T"
