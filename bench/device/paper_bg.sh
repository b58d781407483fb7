#!/bin/bash
# A paper run longer than one device call (10 minutes): start it in the background on a warm
# machine, then poll it from later calls (the machine stays held up to 30 minutes while
# calls keep coming within 30 s of each other).
#   bash bench/device/paper_bg.sh start 100 3 both   # scale, seeds, protocol (quasi_static|thesis|both)
#   bash bench/device/paper_bg.sh poll            # the log's tail; the JSON to $OUT when done
D=$HOME/paper_bg
case "$1" in
  start)
    mkdir -p $D
    nohup python3 bench/paper.py --scale "${2:-100}" --device cuda:0 --protocol "${4:-both}" --seeds "${3:-3}" \
      --out $D/out --json $D/paper.json > $D/log.txt 2>&1 &
    echo "started pid $!" ;;
  poll)
    grep -v "^Module\|^Warp" $D/log.txt | tail -20
    cp $D/out/*_summary.json $OUT/ 2>/dev/null; ls $D/out 2>/dev/null
    if [ -f $D/paper.json ]; then cp $D/paper.json $OUT/; echo "done: paper.json copied"; else echo "running"; fi ;;
esac
