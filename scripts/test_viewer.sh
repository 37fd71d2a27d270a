#!/usr/bin/env bash
# The viewer's window, tested for real under Xvfb (SPEC section 8, issue 11):
# `mdwt view examples/brain --width 512 --height 512` opens a window whose title counts
# samples per pixel up while idle; a left drag (xdotool) restarts the count and changes
# the picture on screen (two `xwd` screenshots of the window differ); `s` and `S` write
# a PNG and an EXR; `c` prints a --camera line that `mdwt render` accepts; `h` prints
# the help; Escape quits with status 0; a truncated raw file is one error line and
# status 2; and in a small view moved by orbit, pan and wheel, `mdwt render` with the
# camera `c` printed writes the very bytes the viewer's `s` wrote.
#
# It also prints what it measured (samples per pixel 6 s after the first frame, the
# time from each xdotool motion to the first presented frame of the new view) from the
# viewer's event log (MDWT_VIEW_LOG); those figures are reported, never asserted.
#
# Non-interactive: installs xvfb, xdotool, x11-apps and the X libraries winit loads
# with apt-get if any is missing, starts its own Xvfb on a free display, and stops
# every process it started on any exit. Exit status 0 only if every check passed.
#
# Environment: MDWT=path/to/mdwt (default: `cargo build --release -p mdwt-cli`),
# VIEWER_ARTIFACTS=dir (keep the screenshots, as PNG, and the logs there),
# VIEWER_ARGS="..." (what to view instead of `examples/brain --width 512 --height
# 512`, with absolute paths: the same checks and figures for any input).
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
fail() {
    echo "test_viewer: FAIL: $*" >&2
    exit 1
}
note() { echo "test_viewer: $*"; }

# --- packages --------------------------------------------------------------------
# winit opens these with dlopen at run time (seen with LD_DEBUG=libs): libX11,
# libX11-xcb, libXcursor, libXi, libXrandr, libxkbcommon(-x11) and libxcb.
packages=(xvfb xdotool x11-apps libx11-6 libx11-xcb1 libxcursor1 libxrandr2 libxi6
    libxkbcommon-x11-0 libxcb1)
missing=()
for p in "${packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    note "installing ${missing[*]}"
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get update -qq >/dev/null || fail "apt-get update failed"
    $sudo apt-get install -y -qq "${missing[@]}" >/dev/null || fail "apt-get install ${missing[*]} failed"
fi
for c in Xvfb xdotool xwd python3; do
    command -v "$c" >/dev/null || fail "$c not found"
done

# --- the program -----------------------------------------------------------------
if [ -z "${MDWT:-}" ]; then
    note "building mdwt (release)"
    (cd "$repo" && cargo build --release -q -p mdwt-cli) || fail "cargo build failed"
    MDWT="${CARGO_TARGET_DIR:-$repo/target}/release/mdwt"
fi
[ -x "$MDWT" ] || fail "$MDWT is not an executable"

# --- processes and cleanup ---------------------------------------------------------
work=$(mktemp -d)
xvfb_pid=""
viewer_pid=""
cleanup() {
    status=$?
    if [ -n "$viewer_pid" ] && kill -0 "$viewer_pid" 2>/dev/null; then
        kill "$viewer_pid" 2>/dev/null || true
        wait "$viewer_pid" 2>/dev/null || true
    fi
    if [ -n "$xvfb_pid" ] && kill -0 "$xvfb_pid" 2>/dev/null; then
        kill "$xvfb_pid" 2>/dev/null || true
        wait "$xvfb_pid" 2>/dev/null || true
    fi
    if [ $status -ne 0 ]; then
        for f in stderr stdout; do
            [ -s "$work/viewer.$f" ] && { echo "--- viewer $f:" >&2; tail -n 30 "$work/viewer.$f" >&2; }
        done
        [ -s "$work/viewer.events" ] && { echo "--- viewer log (last lines):" >&2; grep -v motion "$work/viewer.events" | tail -n 15 >&2; }
    fi
    if [ -n "${VIEWER_ARTIFACTS:-}" ]; then
        mkdir -p "$VIEWER_ARTIFACTS"
        cp "$work"/*.png "$work"/*.events "$work"/*.stdout "$work"/*.stderr "$VIEWER_ARTIFACTS"/ 2>/dev/null || true
    fi
    rm -rf "$work"
    exit $status
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# --- Xvfb on a free display --------------------------------------------------------
# -displayfd: Xvfb picks a free display itself and writes its number once it accepts
# connections, so that no other X server (of another user or test) is raced for one.
# -noreset: an X server resets when its last client leaves and refuses connections
# meanwhile; each viewer here is the last client when it quits.
Xvfb -displayfd 3 -screen 0 800x600x24 -nolisten tcp -noreset 3>"$work/display" >"$work/xvfb.log" 2>&1 &
xvfb_pid=$!
for _ in $(seq 1 300); do
    [ -s "$work/display" ] && break
    kill -0 "$xvfb_pid" 2>/dev/null || fail "Xvfb did not start: $(cat "$work/xvfb.log")"
    sleep 0.1
done
[ -s "$work/display" ] || fail "Xvfb gave no display within 30 s: $(cat "$work/xvfb.log")"
export DISPLAY=":$(head -n 1 "$work/display")"
xdotool getdisplaygeometry >/dev/null 2>&1 || fail "Xvfb $DISPLAY does not answer: $(cat "$work/xvfb.log")"

# --- helpers ---------------------------------------------------------------------
now() { date +%s.%N; }
# Sleeps $1 seconds in a way a signal interrupts (bash runs traps only between
# foreground commands, but at once during `wait`).
pause() {
    sleep "$1" &
    wait $! || true
}
# The window's spp count, from its title `mdwt — <scene> — <N> spp — <F> fps`.
title_spp() {
    local t
    t=$(xdotool getwindowname "$wid" 2>/dev/null) || return 1
    # (Any bytes between the parts: the dashes are UTF-8 whatever the locale.)
    [[ $t =~ ^mdwt\ .+\ ([0-9]+)\ spp\ .+\ [0-9.]+\ fps$ ]] || { echo "bad title: $t" >&2; return 1; }
    echo "${BASH_REMATCH[1]}"
}
# Waits until the title shows at least $1 spp (up to $2 seconds).
wait_spp() {
    local end
    end=$(($(date +%s) + $2))
    while [ "$(date +%s)" -le "$end" ]; do
        kill -0 "$viewer_pid" 2>/dev/null || fail "the viewer died"
        [ "$(title_spp)" -ge "$1" ] && return 0
        sleep 0.1
    done
    fail "the title did not reach $1 spp within $2 s (it shows $(title_spp) spp)"
}
# The window's pixels as PNG ($2) from an xwd dump ($1); prints their SHA-256.
xwd_to_png() {
    python3 - "$1" "$2" <<'EOF'
import hashlib, struct, sys, zlib
data = open(sys.argv[1], "rb").read()
f = struct.unpack(">25I", data[:100])
header, width, height, bpp, stride, ncolors = f[0], f[4], f[5], f[11], f[12], f[19]
if bpp != 32:
    sys.exit(f"xwd: {bpp} bits per pixel, expected 32")
little = f[7] == 0  # byte_order: 0 = LSBFirst
start = header + 12 * ncolors
rows = []
for y in range(height):
    row = data[start + y * stride : start + y * stride + 4 * width]
    out = bytearray()
    for x in range(width):
        b0, b1, b2, b3 = row[4 * x : 4 * x + 4]
        out += bytes((b2, b1, b0)) if little else bytes((b1, b2, b3))
    rows.append(b"\0" + bytes(out))
raw = b"".join(rows)
def chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
open(sys.argv[2], "wb").write(png)
print(hashlib.sha256(raw).hexdigest())
EOF
}
# Screenshot of the window as $1.png; prints the SHA-256 of its pixels.
screenshot() {
    xwd -silent -id "$wid" >"$work/$1.xwd" || fail "xwd failed"
    xwd_to_png "$work/$1.xwd" "$work/$1.png" || fail "cannot read the xwd dump"
}

# --- bad input ---------------------------------------------------------------------
# Found while the window is up (the input loads on the render thread): the window
# closes and the usual one error line and status 2 follow.
head -c 1000 /dev/zero >"$work/short_8x8x8_float32.raw"
set +e
"$MDWT" view --raw "$work/short_8x8x8_float32.raw" >"$work/bad.stdout" 2>"$work/bad.stderr"
code=$?
set -e
[ "$code" -eq 2 ] || fail "a truncated raw file: exit status $code, expected 2"
[ "$(wc -l <"$work/bad.stderr")" -eq 1 ] && grep -q '^error: .*short_8x8x8_float32.raw' "$work/bad.stderr" ||
    fail "a truncated raw file: expected one error line naming it, got: $(cat "$work/bad.stderr")"

# --- the viewer --------------------------------------------------------------------
read -r -a view_args <<<"${VIEWER_ARGS:-$repo/examples/brain --width 512 --height 512}"
want_size=""
for i in "${!view_args[@]}"; do
    case "${view_args[$i]}" in
    --width) want_w=${view_args[$((i + 1))]} ;;
    --height) want_h=${view_args[$((i + 1))]} ;;
    esac
done
[ -n "${want_w:-}" ] && [ -n "${want_h:-}" ] && want_size="${want_w}x${want_h}"
# Starts `mdwt view "$@"` in the current directory (where its screenshots go), with
# its log, stdout and stderr in $work/$name.*, and waits for its window ($wid).
launch() {
    local name=$1
    shift
    MDWT_VIEW_LOG="$work/$name.events" "$MDWT" view "$@" >"$work/$name.stdout" 2>"$work/$name.stderr" &
    viewer_pid=$!
    wid=""
    for _ in $(seq 1 300); do
        if ! kill -0 "$viewer_pid" 2>/dev/null; then
            set +e
            wait "$viewer_pid"
            code=$?
            set -e
            viewer_pid=""
            fail "the viewer exited (status $code) before opening a window: $(cat "$work/$name.stderr")"
        fi
        wid=$(xdotool search --onlyvisible --name '^mdwt ' 2>/dev/null | head -n 1) || true
        [ -n "$wid" ] && return 0
        sleep 0.1
    done
    fail "no viewer window within 30 s"
}
# Presses Escape and expects the viewer to exit with status 0, without errors in $1.
quit() {
    xdotool key Escape
    for _ in $(seq 1 200); do
        kill -0 "$viewer_pid" 2>/dev/null || break
        sleep 0.1
    done
    kill -0 "$viewer_pid" 2>/dev/null && fail "the viewer did not quit within 20 s of Escape"
    set +e
    wait "$viewer_pid"
    code=$?
    set -e
    viewer_pid=""
    [ "$code" -eq 0 ] || fail "Escape: exit status $code, expected 0"
    if grep -qE '^error|panicked' "$1"; then
        fail "the viewer reported an error: $(cat "$1")"
    fi
}

cd "$work"
start=$(now)
launch viewer "${view_args[@]}"
geometry=$(xdotool getwindowgeometry "$wid")
if [ -n "$want_size" ]; then
    [[ $geometry == *"Geometry: $want_size"* ]] || fail "window is not $want_size: $geometry"
fi
note "window $wid seen $(python3 -c "print(f'{$(now) - $start:.2f}')") s after the start"

# Idle: the count goes up.
wait_spp 2 60
first=$(title_spp)
pause 1
second=$(title_spp)
[ "$second" -gt "$first" ] || fail "spp did not grow while idle ($first, then $second)"
# Let it refine for 6 s after the first frame, as the measurement asks.
first_frame=$(awk '$2 == "present" { print $1; exit }' viewer.events)
[ -n "$first_frame" ] || fail "no frame presented"
pause "$(python3 -c "import time; print(max(0.0, $first_frame + 6.2 - time.time()))")"
wait_spp 10 60
pixels_before=$(screenshot before)
before_spp=$(title_spp)

# A drag: orbit by 120 pixels right and 30 down in 15 motions, starting inside the
# window (the button's implicit grab keeps the motions coming outside it).
[[ $geometry =~ Geometry:\ ([0-9]+)x([0-9]+) ]] || fail "cannot read the window size: $geometry"
xdotool windowfocus "$wid" 2>/dev/null || true
xdotool mousemove --window "$wid" $((BASH_REMATCH[1] / 3)) $((BASH_REMATCH[2] / 2))
sleep 0.3
xdotool mousedown 1
: >"$work/sent"
for _ in $(seq 1 15); do
    t=$(now)
    xdotool mousemove_relative -- 8 2
    echo "$t $(now)" >>"$work/sent"
    sleep 0.03
done
xdotool mouseup 1
sleep 0.05
after_spp=$(title_spp)
[ "$after_spp" -lt "$before_spp" ] || fail "spp did not restart after the drag ($before_spp, then $after_spp)"
grep -q ' input seq=[0-9]* camera' viewer.events || fail "the drag sent no camera"
wait_spp 2 60
pixels_after=$(screenshot after)
[ "$pixels_before" != "$pixels_after" ] || fail "the picture on screen did not change after the drag"
note "drag: spp $before_spp -> $after_spp, picture changed"

# Keys: screenshots, the camera line, the help.
xdotool key s
xdotool key S
xdotool key c
xdotool key h
for _ in $(seq 1 100); do
    [ -f mdwt-view-0001.png ] && [ -f mdwt-view-0002.exr ] && grep -q '^--camera ' viewer.stdout &&
        grep -q 'controls' viewer.stdout && break
    sleep 0.1
done
[ -s mdwt-view-0001.png ] || fail "s wrote no mdwt-view-0001.png"
[ -s mdwt-view-0002.exr ] || fail "S wrote no mdwt-view-0002.exr"
grep -q '^wrote \./mdwt-view-0001.png' viewer.stdout || fail "s did not print the path"
camera=$(grep '^--camera ' viewer.stdout | tail -n 1 | cut -d' ' -f2)
[ -n "$camera" ] || fail "c printed no --camera line"
grep -q 'left drag' viewer.stdout || fail "h printed no help"
"$MDWT" render "$repo/examples/brain" --camera "$camera" --width 32 --height 32 --spp 1 \
    -o "$work/still.png" --quiet || fail "mdwt render rejects the printed camera $camera"

# Escape quits with status 0.
quit viewer.stderr

# --- the camera line renders the same picture ----------------------------------------
# Orbit, pan and dolly a small view until it stops refining at 8 spp, print its camera
# and write it: `mdwt render` with that camera at 8 spp writes the very same bytes.
mkdir "$work/still" && cd "$work/still"
launch still "$repo/examples/brain" --width 64 --height 48 --spp 8
# Input before the renderer is ready (loading, building) is dropped: wait for a frame.
wait_spp 1 60
xdotool windowfocus "$wid" 2>/dev/null || true
xdotool mousemove --window "$wid" 20 20 mousedown 1 mousemove_relative -- 15 5 \
    mousemove_relative -- 15 5 mouseup 1
xdotool mousedown 2 mousemove_relative -- 5 5 mouseup 2
xdotool click 4
pause 1
wait_spp 8 60
[ "$(grep -c ' camera$' "$work/still.events")" -ge 4 ] ||
    fail "orbit, pan and wheel did not each move the camera"
xdotool key c s
for _ in $(seq 1 100); do
    [ -f mdwt-view-0001.png ] && grep -q '^--camera ' "$work/still.stdout" && break
    sleep 0.1
done
camera=$(grep '^--camera ' "$work/still.stdout" | tail -n 1 | cut -d' ' -f2)
[ -n "$camera" ] && [ -s mdwt-view-0001.png ] || fail "c or s did nothing in the small view"
quit "$work/still.stderr"
"$MDWT" render "$repo/examples/brain" --camera "$camera" --width 64 --height 48 --spp 8 \
    -o render.png --quiet || fail "mdwt render rejects the printed camera $camera"
cmp -s render.png mdwt-view-0001.png ||
    fail "mdwt render --camera $camera does not write the picture the viewer wrote"
note "the printed camera renders the viewer's picture byte for byte"
cd "$work"

# --- figures (reported, not asserted) ----------------------------------------------
python3 - "$work/viewer.events" "$work/sent" "$start" <<'EOF'
import sys
log = []
for line in open(sys.argv[1]):
    t, rest = line.split(None, 1)
    log.append((float(t), rest.split()))
presents = [(t, dict(kv.split("=") for kv in w[1:])) for t, w in log if w[0] == "present"]
first = presents[0][0]
start = float(sys.argv[3])
window = next(t for t, w in log if w[0] == "window")
ready = next(t for t, w in log if w[0] == "ready")
print(f"test_viewer: measured: window {window - start:.2f} s after the start, renderer ready "
      f"{ready - start:.2f} s, first frame {first - start:.2f} s")
at6 = max((int(kv["spp"]) for t, kv in presents if t <= first + 6.0 and int(kv["gen"]) == 0), default=0)
print(f"test_viewer: measured: {at6} spp 6 s after the first frame (idle)")
idle = [kv for t, kv in presents if t <= first + 6.0 and kv["gen"] == "0" and kv["preview_block"] == "0"]
if len(idle) > 2:
    med = lambda v: sorted(v)[len(v) // 2]
    print(f"test_viewer: measured: idle passes: median {med([int(kv['pass_spp']) for kv in idle])} spp "
          f"in {med([float(kv['pass_ms']) for kv in idle]):.0f} ms, {len(idle) / 6.0:.1f} frames/s")
calls = [tuple(map(float, line.split())) for line in open(sys.argv[2])]
sent = [a for a, b in calls]
took = sorted((b - a) * 1e3 for a, b in calls)
print(f"test_viewer: measured: each xdotool motion command itself took median {took[len(took) // 2]:.0f} ms, "
      f"max {took[-1]:.0f} ms (process start included)")
motions = [t for t, w in log if w[:2] == ["event", "motion"]]
seen = sorted((min(m for m in motions if m >= s) - s) * 1e3 for s in sent if any(m >= s for m in motions))
print(f"test_viewer: measured: xdotool motion -> event handled by the window: "
      f"median {seen[len(seen) // 2]:.0f} ms, max {seen[-1]:.0f} ms")
ticks = sorted(float(w[1].split("=")[1]) for t, w in log if w[0] == "tick" and t > first)
if ticks:
    print(f"test_viewer: measured: the window's 250 ms timer woke late by median "
          f"{ticks[len(ticks) // 2]:.1f} ms, max {ticks[-1]:.1f} ms over {len(ticks)} wake-ups while passes ran")
# Each motion's own camera: the first motion event the window handled after the
# xdotool command started, the command it sent next, and the first frame presented
# that reflects that command (`input` at least its sequence number).
lat, after_return = [], []
for s, e in calls:
    ev = next((i for i, (t, w) in enumerate(log) if t >= s and w[:2] == ["event", "motion"]), None)
    if ev is None:
        continue
    seq = next((int(w[1].split("=")[1]) for t, w in log[ev:] if w[0] == "input" and w[-1] == "camera"), None)
    if seq is None:
        continue
    shown = next((t for t, kv in presents if t >= s and int(kv["input"]) >= seq), None)
    if shown is not None:
        lat.append((shown - s) * 1e3)
        after_return.append(max(0.0, shown - e) * 1e3)
if lat:
    lat.sort()
    previews = sum(1 for t, kv in presents if kv["preview_block"] != "0")
    print(f"test_viewer: measured: xdotool motion -> first frame of the new view: "
          f"median {lat[len(lat) // 2]:.0f} ms, max {lat[-1]:.0f} ms over {len(lat)} motions "
          f"({previews} preview frames)")
    after_return.sort()
    print(f"test_viewer: measured: xdotool motion command returned -> first frame of the new view: "
          f"median {after_return[len(after_return) // 2]:.0f} ms, max {after_return[-1]:.0f} ms")
release = [t for t, w in log if w[:4] == ["event", "button", "Left", "Released"]]
if release:
    r = release[-1]
    full = [t for t, kv in presents if t > r and int(kv["spp"]) >= 1]
    if full:
        print(f"test_viewer: measured: button release -> first accumulated (1 spp) frame: "
              f"{(full[0] - r) * 1e3:.0f} ms")
EOF
note "PASS"
