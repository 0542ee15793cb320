#!/bin/bash
cd /work/main; source .venv/bin/activate
for i in $(seq 1 10); do
  rm -rf /tmp/sigexp$i
  python /work/runs/sigexp.py /tmp/sigexp$i > /tmp/sigexp$i.log 2>&1 &
  pid=$!
  d=$(python3 -c "import random; print(round(random.uniform(6,12),2))")
  sleep $d; kill -TERM $pid; wait $pid
  echo "run $i after $d s: $(grep -a -o 'ENDED WITH.*' /tmp/sigexp$i.log | head -1)" >> /work/runs/sigexp.txt
done
