#!/bin/bash
# Cost of the switches to scenes that do not use them: the binary of main's tip before
# this change (BASE) and after it (NEW), interleaved, repose-slot-ci seed 1, 1 thread,
# for cdt and cdt-relative; prints model,binary,rep,wall_s,pairs_s,gather_s,steps per run.
set -e
BASE=${BASE:?binary before}; NEW=${NEW:?binary after}; OUT=${OUT:-bench}
mkdir -p "$OUT"
echo model,binary,rep,wall_s,pairs_s,gather_s,steps
for rep in 1 2 3; do for model in cdt cdt-relative; do for b in base new; do
  bin=$BASE; [ $b = new ] && bin=$NEW
  d=$OUT/$model-$b-$rep
  "$bin" run repose-slot-ci --threads 1 --no-vtk --out "$d" \
    --set pairs.glass/glass.rolling_model=$model --set pairs.glass/steel.rolling_model=$model > "$d.log" 2>&1
  python3 -c "import json,sys; m=json.load(open('$d/metrics.json')); print('$model,$b,$rep,%.3f,%.3f,%.3f,%d' % (m['wall_time_s'], m['extra']['stage_times']['pairs_s'], m['extra']['stage_times']['gather_s'], m['steps']))"
done; done; done
