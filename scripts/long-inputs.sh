#!/usr/bin/env bash
# Long inputs, measured (README, "Long inputs"): a 10-minute BVH (18 000 frames at 30 fps)
# through `waymark check`, and a scene with a 200 000-triangle target through
# `waymark generate`. Prints each command's wall time and peak memory (GNU time).
#   scripts/long-inputs.sh [BUILD_DIR]      (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
work="${WAYMARK_LONG_DIR:-out/long-inputs}"
mkdir -p "$work"
W="$build/waymark"

# 1. A 200k-triangle closed box (0.8 x 0.45 x 0.8 m, a seat), each side a 129 x 129 grid.
awk -v n=129 'BEGIN {
  sx = 0.8; sy = 0.45; sz = 0.8; v = 0
  for (f = 0; f < 6; f++) {
    base = v
    for (i = 0; i <= n; i++) for (j = 0; j <= n; j++) {
      u = i / n; w = j / n
      if (f == 0) { x = u; y = w; z = 0 } else if (f == 1) { x = w; y = u; z = 1 }
      else if (f == 2) { x = 0; y = u; z = w } else if (f == 3) { x = 1; y = w; z = u }
      else if (f == 4) { x = w; y = 0; z = u } else { x = u; y = 1; z = w }
      printf "v %.6f %.6f %.6f\n", (x - 0.5) * sx, y * sy, (z - 0.5) * sz; v++
    }
    for (i = 0; i < n; i++) for (j = 0; j < n; j++) {
      a = base + i * (n + 1) + j + 1; b = a + 1; c = a + n + 1; d = c + 1
      printf "f %d %d %d\nf %d %d %d\n", a, c, d, a, d, b
    }
  } }' > "$work/ottoman_200k.obj"
room="$(pwd)/examples/cluttered_room"
cat > "$work/scene_200k.json" <<JSON
{
  "waymark_scene": 1,
  "objects": [
    { "name": "ottoman", "mesh": "ottoman_200k.obj", "position": [0, 0, -2.2], "target": true, "action": "sit" },
    { "name": "table", "mesh": "$room/../meshes/table.obj", "position": [0, 0, 0.4] },
    { "name": "box_a", "mesh": "$room/../meshes/box_small.obj", "position": [-1.9, 0, -0.8] }
  ],
  "start": { "position": [0.2, 2.6], "facing_deg": 180 },
  "end": { "position": [2.6, 2.2] }
}
JSON

# 2. A 10-minute motion: a generated sample's frames repeated to 18 000.
"$W" -q generate examples/cluttered_room/scene.json -o "$work/seed" --seed 1
awk -v want=18000 '
  /^Frames:/ { print "Frames: " want; next }
  /^Frame Time:/ { print; motion = 1; next }
  !motion { print; next }
  { rows[n++] = $0 }
  END { for (k = 0; k < want; k++) print rows[k % n] }' "$work/seed/sample_000.bvh" > "$work/ten_minutes.bvh"

measure() {
  local name="$1"; shift
  /usr/bin/time -f "$name: %e s wall, %M KiB peak" "$@" > /dev/null
}
echo "inputs: $(grep -c '^f ' "$work/ottoman_200k.obj") triangles, $(($(wc -l < "$work/ten_minutes.bvh") - $(grep -n '^Frame Time' "$work/ten_minutes.bvh" | cut -d: -f1))) frames"
measure "check, 10-minute BVH (18000 frames), cluttered room" "$W" -q check examples/cluttered_room/scene.json "$work/ten_minutes.bvh" -o "$work/check"
measure "check, 841-frame BVH, cluttered room (for scale)" "$W" -q check examples/cluttered_room/scene.json "$work/seed/sample_000.bvh" -o "$work/check_short"
measure "generate, 200k-triangle target scene, 1 sample" "$W" -q generate "$work/scene_200k.json" -o "$work/gen_200k"
measure "generate, cluttered room (for scale), 1 sample" "$W" -q generate examples/cluttered_room/scene.json -o "$work/gen_room"

# 3. The view page of the 200k scene: the ottoman simplified for display to the default
# budget, and unsimplified (--max-triangles 100000000, the page as it was before OpenMesh
# decimation). Page size, and the wall time of headless Chromium loading it until the first
# frame is drawn (median of 3; an empty page's time is the browser's own start).
browser="$(command -v chromium || true)"
load_time() {  # PAGE -> median seconds
  local t=()
  for k in 1 2 3; do
    local p; p="$(mktemp -d)"
    local s; s=$(date +%s.%N)
    "$browser" --headless --no-sandbox --disable-gpu --use-gl=swiftshader --enable-unsafe-swiftshader \
      --virtual-time-budget=4000 --user-data-dir="$p" --dump-dom "file://$1" > "$p/dom.html" 2> /dev/null
    t+=("$(awk -v a="$s" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }')")
    grep -q 'data-status="ok"' "$p/dom.html" || [ "$1" = "$work/empty.html" ] || echo "  (page did not report ok: $1)"
    rm -rf "$p"
  done
  printf '%s\n' "${t[@]}" | sort -n | sed -n 2p
}
"$W" -q view "$work/gen_200k" -o "$work/view_200k.html"
"$W" -q view "$work/gen_200k" -o "$work/view_200k_full.html" --max-triangles 100000000
for page in view_200k_full view_200k; do
  echo "view page $page.html: $(stat -c %s "$work/$page.html") bytes"
done
if [ -n "$browser" ]; then
  echo '<html><body data-status="ok"></body></html>' > "$work/empty.html"
  echo "chromium load, empty page: $(load_time "$work/empty.html") s"
  for page in view_200k_full view_200k; do
    echo "chromium load, $page.html: $(load_time "$(pwd)/$work/$page.html") s"
  done
fi
