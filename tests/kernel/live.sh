# live.sh - sourced by the guest's /init (busybox sh): `sfm run` live on
# vivid's loopback. vivid_feed plays the rendered sequence /seq into the
# output node; `sfm run` captures it through platform/capture_v4l2.c, runs
# the estimator in its 33 ms loop, streams MAVLink out of the guest on
# /dev/ttyS1 (QEMU writes it to a host file), records what it processed,
# and has heap calls counted (heapcount.so). Then: the output side stops,
# the device is unbound and bound again, SIGTERM. Everything the host-side
# check (tests/kernel/check_live.py) needs is printed with a prefix:
#   LIVE_RUN_EXIT, LIVE_TERM_AT, LIVE_JSON, TRAJ, match, LIVE_CMP, heapcount.
L=/tmp/live; mkdir -p $L
up() { cut -d' ' -f1 /proc/uptime; }
NF=$(cat /seq/nframes)
echo "live: $NF frames in /seq, uptime $(up) s"
CONF=/live.yaml
if [ -n "${GPIO_CHIP:-}" ]; then   # the cycle pulse and the status LED on the sim chip
    CONF=$L/live.yaml
    cp /live.yaml $CONF
    printf 'gpio:\n  chip: %s\n  cycle_line: 4\n  led_line: 5\n' "$GPIO_CHIP" >>$CONF
fi
# lock-step on the recording's times.txt: one line per processed frame (the
# trajectory has lines only from the filter's start on)
/bin/vivid_feed /seq $NF --follow $L/rec/times.txt --wait-file $L/rec/times.txt --hold-s 0.5 --tail-s 1.0 >$L/feed.log 2>&1 &
FEED=$!
sleep 0.5   # the feeder selects HDMI, sets the loopback controls and streams frame 0 first
LD_PRELOAD=/lib/heapcount.so /bin/sfm run --config $CONF --trajectory $L/traj.tum --record $L/rec \
    --summary-json $L/run.json >$L/run.log 2>&1 &
SFM=$!
# while the sequence plays: sample the GPIO lines (when there is a sim chip);
# stop the feeder if sfm run died (a set-up error must not hang the guest)
i=0; c0=0; c1=0; l0=0; l1=0
while kill -0 $FEED 2>/dev/null && [ $i -lt 20000 ]; do
    if ! kill -0 $SFM 2>/dev/null; then echo "live: sfm run exited early"; kill $FEED; break; fi
    if [ -n "${GPIO_CHIP:-}" ]; then
        [ "$(cat $GPIO_SIM/sim_gpio4/value)" = 1 ] && c1=$((c1 + 1)) || c0=$((c0 + 1))
        [ "$(cat $GPIO_SIM/sim_gpio5/value)" = 1 ] && l1=$((l1 + 1)) || l0=$((l0 + 1))
    else
        sleep 0.1
    fi
    i=$((i + 1))
done
[ -n "${GPIO_CHIP:-}" ] && echo "LIVE_GPIO cycle_low $c0 cycle_high $c1 led_off $l0 led_on $l1"
wait $FEED; echo "live: feeder exit $? at $(up) s"; cat $L/feed.log
sleep 1.5   # output stopped: vivid shows its own pattern now
echo "live: unbinding vivid.0 at $(up) s (camera disappears)"
echo vivid.0 > /sys/bus/platform/drivers/vivid/unbind
sleep 3
echo "live: binding vivid.0 again at $(up) s"
echo vivid.0 > /sys/bus/platform/drivers/vivid/bind
sleep 4
echo "LIVE_TERM_AT $(up)"
kill -TERM $SFM; wait $SFM; echo "LIVE_RUN_EXIT $?"
[ -n "${GPIO_CHIP:-}" ] && echo "LIVE_GPIO_AFTER cycle $(cat $GPIO_SIM/sim_gpio4/value) led $(cat $GPIO_SIM/sim_gpio5/value)"
sed 's/^/  run| /' $L/run.log
echo "LIVE_JSON $(cat $L/run.json)"
sed 's/^/TRAJ /' $L/traj.tum
sed 's/^/RECT /' $L/rec/times.txt
/bin/seq_match $L/rec /seq $NF
echo "live: replaying the recording at $(up) s"
/bin/sfm replay $L/rec --config $CONF --trajectory $L/replay.tum 2>$L/replay.log
echo "live: replay exit $? at $(up) s"
if cmp $L/traj.tum $L/replay.tum; then echo "LIVE_CMP identical $(wc -l < $L/traj.tum) lines"; else echo "LIVE_CMP differ"; tail -3 $L/replay.log; fi

# sfm record from the camera (vivid, bound again: its own webcam pattern)
echo "live: sfm record at $(up) s"
/bin/sfm record --config /live.yaml --out $L/rec2 --frames 15 2>$L/record.log
echo "LIVE_RECORD exit $? pgm $(ls $L/rec2 | grep -c pgm) times $(wc -l < $L/rec2/times.txt) camera $(ls $L/rec2/camera.yaml 2>/dev/null | wc -l)"
sed 's/^/  record| /' $L/record.log
/bin/sfm record --config /live.yaml --out $L/rec3 2>$L/record3.log &
R3=$!; sleep 2; kill -INT $R3; wait $R3
echo "LIVE_RECORD_SIGINT exit $? pgm $(ls $L/rec3 | grep -c pgm) times $(wc -l < $L/rec3/times.txt)"
sed 's/^/  record| /' $L/record3.log
/bin/sfm replay $L/rec2 --trajectory $L/rec2.tum 2>/dev/null
echo "LIVE_RECORD_REPLAY exit $? lines $(wc -l < $L/rec2.tum)"
# a baud rate the UART cannot make (a 16550 tops out at 115200): a clear error, not a slow stream
sed 's|serial:/dev/ttyS1:115200|serial:/dev/ttyS1:921600|' /live.yaml >$L/baud.yaml
/bin/sfm run --config $L/baud.yaml --frames 1 2>$L/baud.log; echo "LIVE_BAUD exit $? $(head -c 300 $L/baud.log)"
