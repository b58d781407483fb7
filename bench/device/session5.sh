#!/bin/bash
# One device call (<= 600 s): sweep M, then the large paper run (scale 215, one GRF seed and
# CP, the thesis protocol) in the background, its summaries copied to $OUT until it ends or
# the call's time is nearly up (paper_bg.sh poll continues it from a later call).
SECONDS=0
bash bench/device/sweep_m.sh
bash bench/device/paper_bg.sh start "${1:-215}" "${2:-1}" "${3:-thesis}"
while [ $SECONDS -lt ${4:-570} ] && [ ! -f $HOME/paper_bg/paper.json ]; do
  sleep 10
  cp $HOME/paper_bg/out/*_summary.json $OUT/ 2>/dev/null
done
bash bench/device/paper_bg.sh poll
