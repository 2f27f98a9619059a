#!/bin/bash
# Inside the Blender chroot: an Xvfb screen and door_ajar.blend in a Blender window driven by
# gui_viewport.py (Rendered viewport, drag, camera view, screenshots). Used by the real-Blender
# test and bench/bench_real_viewport.py. The extension comes from $BLENDER_USER_RESOURCES.
#   gui_session.sh DISPLAY_NUMBER OUT_DIR SAMPLES SCREEN(WxH)
set -u
n=$1 out=$2 samples=$3 screen=$4
mkdir -p "$out"
Xvfb ":$n" -screen 0 "${screen}x24" -nolisten tcp >"$out/xvfb.log" 2>&1 &
xpid=$!
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X$n" ] && break; sleep 0.1; done
DISPLAY=":$n" timeout 400 blender /vxpg/sample_blends/door_ajar.blend --python /vxpg/tests_blender/gui_viewport.py \
  -- "$out" "$samples" >"$out/blender.log" 2>&1
rc=$?
kill "$xpid"
exit $rc
