#!/usr/bin/env bash
# The held-out quality benchmark (issue 14; figures defined in ../shared/design/metrics.md).
# One fixed protocol, one table (Markdown + JSON) that the README quotes as is:
#   inputs   the 7 held-out SAMP takes rebuilt as scenes (`waymark dataset scene`, the take's
#            object, start and end; the anchor is dropped so Waymark's anchor finder picks
#            it, and the take's first frame is the start pose — nothing else from the take)
#            and 5 cluttered scenes: the bundled room and bench/scenes/ (Poly Haven furniture
#            that is not in the training data: a sofa, a stool, a cabinet, a bookshelf, a
#            table; not tuned on);
#   runs     SAMPLES samples per scene (default 10, seed 1; SEED=K another draw) at guidance s = 0.25, 0.5, 0.75
#            and unguided (s = 1), STEPS DDIM steps (default 10, as `generate`);
#   figures  success; PE / RE to the anchor (the one rule of motion/metrics.h) and, for the
#            held-out takes, PE to where the real person sat; obstacle-penetrating frames;
#            target penetration beyond 3 cm; foot sliding on the frames that walk by
#            geometry; feet below the floor; FD against all of SAMP with the floor of two
#            real halves beside it, and FD by part of the features (trajectory, pelvis, legs,
#            upper body) and by phase (approach, interaction, leaving) in a second table;
#            APD motion / trajectory / pose; seconds per motion.
#            The real held-out takes under the same code (`waymark check` on their scenes)
#            give the rows "real". At s = 0.5 (BEST_OF_LEVEL) two more rows per set: each
#            scene's first sample (the models' own quality), best of N (`--keep 1`) and the
#            network's motion as is (`--raw`, the same seeds).
# Writes OUT/benchmark.md and OUT/benchmark.json (OUT=out/benchmark); RECORD=1 also copies
# them to docs/benchmark/latest.{md,json} and appends the table to docs/benchmark/history.md.
# Needs jq and ../shared/data. About 40 minutes on 2 cores with the defaults (LEVELS="0.5 1.0":
# 26 minutes on an AVX2 AMD EPYC, 2026-12-20).
#   Usage: [LEVELS="0.25 0.5 0.75 1.0"] [SETS="holdout cluttered"] [SEED=1] [RECORD=1] \
#          scripts/benchmark-quality.sh [BUILD_DIR] [SAMPLES] [STEPS] [-- extra generate flags]
set -euo pipefail
cd "$(dirname "$0")/.."
W=$(realpath "${1:-build}")/waymark
N=${2:-10}
STEPS=${3:-10}
shift $(($# < 3 ? $# : 3))
[ "${1:-}" = "--" ] && shift
EXTRA=("$@")
LEVELS=${LEVELS:-0.25 0.5 0.75 1.0}
SETS=${SETS:-holdout cluttered}
SEED=${SEED:-1}
OUT=${OUT:-out/benchmark}
SAMP=../shared/data/samp
HOLD="armchair018 chair_mo017 highstool015 lie_down_9 reebokstep022 sofa020 table018"
CLUTTERED="examples/cluttered_room/scene.json bench/scenes/lounge.json bench/scenes/stool_corner.json
  bench/scenes/bedroom.json bench/scenes/office.json"
command -v jq > /dev/null || { echo "benchmark-quality: needs jq (apt-get install jq)" >&2; exit 2; }
[ -d "$SAMP/motions" ] || { echo "benchmark-quality: $SAMP/motions not found" >&2; exit 2; }
[ -x "$W" ] || { echo "benchmark-quality: $W not built" >&2; exit 2; }

REV=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)  # the code measured (taken now)
rm -rf "$OUT"
mkdir -p "$OUT/scenes" "$OUT/real"
# Held-out scenes: the take's anchor (where the person sat) is kept aside for PE-to-real.
for t in $HOLD; do
  "$W" -q dataset scene "$SAMP/motions/$t.bvh" -o "$OUT/scenes/$t.take.json"
  jq 'del(.objects[].anchor)' "$OUT/scenes/$t.take.json" > "$OUT/scenes/$t.json"
  # The real take under the same code, on its own object.
  "$W" -q check "$OUT/scenes/$t.json" "$SAMP/motions/$t.bvh" -o "$OUT/real/$t"
done

# Per set: a jq summary of the reports (frame-weighted obstacle / target / floor figures,
# foot sliding weighted by walking frames), plus FD / APD from `waymark eval`.
summarize() {  # DIR_WITH_SCENE_FOLDERS [JQ_SLICE]: every sample, or e.g. "[0:1]" for each scene's first
  jq -s "[.[] | .samples${2:-[]}] | flatten" "$1"/*/report.json | jq '. as $s | {
    n: ($s | length),
    success: ($s | map(select(.success)) | length),
    pe: ($s | map(select(.pe_cm != null) | .pe_cm) | if length > 0 then add / length else null end),
    re: ($s | map(select(.re_deg != null) | .re_deg) | if length > 0 then add / length else null end),
    obstacle: (($s | map(.pct_frames_obstacle * .frames) | add) / ($s | map(.frames) | add)),
    target: (($s | map(.pct_frames_target_beyond_contact * .frames) | add) / ($s | map(.frames) | add)),
    floor: (($s | map(.pct_frames_below_floor * .frames) | add) / ($s | map(.frames) | add)),
    slide: (($s | map(.foot_sliding_cm * .walking_frames) | add) / ([($s | map(.walking_frames) | add), 1] | max)),
    frames: ($s | map(.frames) | add)}'
}

pe_real() {  # DIR_WITH_SCENE_FOLDERS: mean PE (cm) to where the real person sat, by the one rule
  # (`waymark check` of each sample against the take's own scene, whose anchor is that place)
  local d j
  for d in "$1"/*/; do
    local name
    name=$(basename "$d")
    [ -f "$OUT/scenes/$name.take.json" ] || continue
    for j in "$d"sample_*.bvh; do
      "$W" -q check "$OUT/scenes/$name.take.json" "$j" --json
    done
  done | jq -s 'map(select(.pe_cm != null) | .pe_cm) | if length > 0 then add / length else null end'
}

# Generates N samples of one scene: generate_scene SCENE SET OUT_DIR [more generate flags].
# Held-out takes start in the take's first pose. Sets $name to the scene's name.
generate_scene() {
  local sc=$1 set=$2 out=$3
  shift 3
  name=$(basename "$sc" .json)
  [ "$name" = scene ] && name=$(basename "$(dirname "$sc")")
  local start=()
  [ "$set" = holdout ] && start=(--start-pose "$SAMP/motions/$name.bvh:0")
  "$W" -q generate "$sc" -o "$out/$name" --samples "$N" --steps "$STEPS" --guidance "$s" --seed "$SEED" \
    "${start[@]}" "$@" "${EXTRA[@]}"
}
# generate_all SET DIR [flags...]: every scene of $scenes into DIR/NAME, each sample also
# copied to DIR/all (the folder `waymark eval` reads).
generate_all() {
  local set=$1 out=$2 label=${3:-}
  shift 2
  mkdir -p "$out/all"
  for sc in $scenes; do
    echo "benchmark: s=$s $set $sc${label:+, $label}" >&2
    generate_scene "$sc" "$set" "$out" "$@"
    for f in "$out/$name"/sample_*.bvh; do
      b=$(basename "$f" .bvh)
      cp "$f" "$out/all/${name}_$b.bvh"
      cp "${f%.bvh}.json" "$out/all/${name}_$b.json"
    done
  done
}

rows="[]"
add_row() { rows=$(jq -c --argjson r "$1" '. + [$r]' <<< "$rows"); }

# The real takes: their own checks, and SAMP against itself for FD's floor.
real=$(jq -s '{n: length,
  obstacle: ((map(.samples[0].pct_frames_obstacle * .samples[0].frames) | add) / (map(.samples[0].frames) | add)),
  target: ((map(.samples[0].pct_frames_target_beyond_contact * .samples[0].frames) | add) / (map(.samples[0].frames) | add)),
  floor: ((map(.samples[0].pct_frames_below_floor * .samples[0].frames) | add) / (map(.samples[0].frames) | add)),
  slide: ((map(.samples[0].foot_sliding_cm * .samples[0].walking_frames) | add) / (map(.samples[0].walking_frames) | add)),
  frames: (map(.samples[0].frames) | add)}' "$OUT"/real/*/report.json)
self=$("$W" -q eval --reference "$SAMP" --generated "$SAMP" --json)
add_row "$(jq -cn --argjson a "$real" --argjson e "$self" '{s: "real", set: "holdout (real takes)", samples: $a.n,
  frames: $a.frames, obstacle_pct: $a.obstacle, target_beyond_contact_pct: $a.target, below_floor_pct: $a.floor,
  foot_sliding_cm: $a.slide, fd_floor: $e.fd_reference_halves, fd_reference_frames: $e.reference.frames,
  foot_sliding_all_samp_cm: $e.reference.foot_sliding_cm, apd_motion: null, apd_trajectory_cm: null, apd_pose: null,
  fd_parts: ($e.fd_parts | map({(.part): .reference_halves}) | add),
  fd_phases: ($e.fd_phases | map({(.phase): .reference_halves}) | add)}')"

for s in $LEVELS; do
  for set in $SETS; do
    dir=$OUT/s$s/$set
    if [ "$set" = holdout ]; then scenes=$(for t in $HOLD; do echo "$OUT/scenes/$t.json"; done); else scenes=$CLUTTERED; fi
    generate_all "$set" "$dir"
    stats=$(summarize "$dir")
    secs=$(jq -s '(map(.timings_ms.total) | add) / (map(.samples | length) | add) / 1000' "$dir"/*/report.json)
    per=$([ "$set" = holdout ] && pe_real "$dir" || echo null)
    ev=$("$W" -q eval --reference "$SAMP" --generated "$dir/all" --json)
    add_row "$(jq -cn --argjson a "$stats" --argjson e "$ev" --arg s "$s" --arg set "$set" --argjson t "$secs" \
      --argjson per "$per" '{s: $s, set: $set, samples: $a.n, frames: $a.frames, success_pct: ($a.success * 100 / $a.n),
      pe_cm: $a.pe, re_deg: $a.re, pe_real_cm: $per, obstacle_pct: $a.obstacle, target_beyond_contact_pct: $a.target,
      below_floor_pct: $a.floor, foot_sliding_cm: $a.slide, fd: $e.generated.fd, fd_floor: $e.fd_reference_halves,
      apd_motion: $e.generated.apd_motion, apd_trajectory_cm: $e.generated.apd_trajectory_cm,
      apd_pose: $e.generated.apd_pose, seconds_per_motion: $t,
      fd_parts: ($e.fd_parts | map({(.part): .generated}) | add),
      fd_phases: ($e.fd_phases | map({(.phase): .generated}) | add)}')"
    # The models' own quality (each scene's first sample) and best of N (`--keep 1` of the
    # same N samples) at the default guidance; FD and APD need more motions than one per scene.
    if [ "$s" = "${BEST_OF_LEVEL:-0.5}" ]; then
      first=$(summarize "$dir" "[0:1]")
      add_row "$(jq -cn --argjson a "$first" --arg s "$s" --arg set "$set, first sample" \
        '{s: $s, set: $set, samples: $a.n, frames: $a.frames, success_pct: ($a.success * 100 / $a.n), pe_cm: $a.pe,
        re_deg: $a.re, obstacle_pct: $a.obstacle, target_beyond_contact_pct: $a.target, below_floor_pct: $a.floor,
        foot_sliding_cm: $a.slide}')"
      for sc in $scenes; do
        echo "benchmark: s=$s $set $sc, best of $N" >&2
        generate_scene "$sc" "$set" "$dir-best" --keep 1
      done
      best=$(summarize "$dir-best")
      bper=$([ "$set" = holdout ] && pe_real "$dir-best" || echo null)
      add_row "$(jq -cn --argjson a "$best" --arg s "$s" --arg set "$set, best of $N" --argjson per "$bper" \
        '{s: $s, set: $set, samples: $a.n, frames: $a.frames, success_pct: ($a.success * 100 / $a.n), pe_cm: $a.pe,
        re_deg: $a.re, pe_real_cm: $per, obstacle_pct: $a.obstacle, target_beyond_contact_pct: $a.target,
        below_floor_pct: $a.floor, foot_sliding_cm: $a.slide}')"
      # The network's motion as is (`--raw`: no contact cleanup, no pose fitting) from the
      # same seeds, so the goals on raw motion (foot sliding) are measured by the same code.
      generate_all "$set" "$dir-raw" --raw
      raw=$(summarize "$dir-raw")
      rper=$([ "$set" = holdout ] && pe_real "$dir-raw" || echo null)
      rev=$("$W" -q eval --reference "$SAMP" --generated "$dir-raw/all" --json)
      add_row "$(jq -cn --argjson a "$raw" --argjson e "$rev" --arg s "$s" --arg set "$set, --raw" --argjson per "$rper" \
        '{s: $s, set: $set, samples: $a.n, frames: $a.frames, success_pct: ($a.success * 100 / $a.n), pe_cm: $a.pe,
        re_deg: $a.re, pe_real_cm: $per, obstacle_pct: $a.obstacle, target_beyond_contact_pct: $a.target,
        below_floor_pct: $a.floor, foot_sliding_cm: $a.slide, fd: $e.generated.fd, fd_floor: $e.fd_reference_halves,
        apd_motion: $e.generated.apd_motion, apd_trajectory_cm: $e.generated.apd_trajectory_cm,
        apd_pose: $e.generated.apd_pose, fd_parts: ($e.fd_parts | map({(.part): .generated}) | add),
        fd_phases: ($e.fd_phases | map({(.phase): .generated}) | add)}')"
    fi
  done
done

# The models measured: generate's --models folder when the extra flags name one.
MODELS_DIR=models
for ((i = 0; i < ${#EXTRA[@]}; i++)); do
  [ "${EXTRA[$i]}" = "--models" ] && [ $((i + 1)) -lt ${#EXTRA[@]} ] && MODELS_DIR=${EXTRA[$((i + 1))]}
done
models=$(for m in "$MODELS_DIR"/*.safetensors; do printf '%s %s\n' "$(basename "$m")" "$(sha256sum "$m" | cut -c1-12)"; done |
  jq -R -s 'split("\n") | map(select(length > 0) | split(" ") | {(.[0]): .[1]}) | add')
jq -n --argjson rows "$rows" --argjson models "$models" --arg date "$(date -u +%Y-%m-%d)" \
  --arg rev "$REV" --arg cpu "$(lscpu | sed -n 's/^Model name: *//p' | head -1)" \
  --argjson n "$N" --argjson steps "$STEPS" --argjson seed "$SEED" --arg extra "${EXTRA[*]:-}" \
  '{date: $date, revision: $rev, cpu: $cpu, samples_per_scene: $n, steps: $steps, seed: $seed, extra_flags: $extra,
    models: $models, rows: $rows}' > "$OUT/benchmark.json"

fmt='def f(d): if . == null then "–" else (. * pow(10; d) | round / pow(10; d) | tostring) end;'
{
  echo "| s | set | samples | success | PE (cm) | RE (°) | PE to the real place (cm) | obstacle frames | in the target > 3 cm | feet > 2 cm below the floor | foot sliding (cm/frame, walking) | FD (floor) | APD motion | APD trajectory (cm) | APD pose | s per motion |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
  jq -r "$fmt"' .rows[] | "| \(.s) | \(.set) | \(.samples) | \(.success_pct | f(0))\(if .success_pct == null then "" else " %" end) | \(.pe_cm | f(1)) | \(.re_deg | f(1)) | \(.pe_real_cm | f(1)) | \(.obstacle_pct | f(2)) % | \(.target_beyond_contact_pct | f(2)) % | \(.below_floor_pct | f(1)) % | \(.foot_sliding_cm | f(3)) | \(.fd | f(1)) (\(.fd_floor | f(1))) | \(.apd_motion | f(2)) | \(.apd_trajectory_cm | f(1)) | \(.apd_pose | f(2)) | \(.seconds_per_motion | f(2)) |"' "$OUT/benchmark.json"
  # Where FD lies: each block of the features alone (`waymark eval`'s FD by part), and all
  # features on the frames of one phase against SAMP's frames of that phase (FD by phase:
  # approach / interaction / leaving, split where sit + lie crosses half its peak); the real
  # row's figures are the floors (SAMP's even against its odd takes).
  echo
  echo "| s | set | FD trajectory | FD pelvis | FD legs | FD upper body | FD approach | FD interaction | FD leaving |"
  echo "|---|---|---|---|---|---|---|---|---|"
  jq -r "$fmt"' .rows[] | select(.fd_parts != null) | "| \(.s) | \(if .s == "real" then "floor (SAMP halves)" else .set end) | \(.fd_parts.trajectory | f(2)) | \(.fd_parts.pelvis | f(2)) | \(.fd_parts.legs | f(1)) | \(.fd_parts["upper body"] | f(1)) | \(.fd_phases.approach | f(1)) | \(.fd_phases.interaction | f(1)) | \(.fd_phases.leaving | f(1)) |"' "$OUT/benchmark.json"
} > "$OUT/benchmark.md"
cat "$OUT/benchmark.md"

if [ "${RECORD:-0}" = 1 ]; then
  mkdir -p docs/benchmark
  cp "$OUT/benchmark.md" docs/benchmark/latest.md
  cp "$OUT/benchmark.json" docs/benchmark/latest.json
  {
    echo
    echo "## $(jq -r '"\(.date), revision \(.revision), \(.cpu), \(.samples_per_scene) samples, \(.steps) steps" + (if .seed != 1 then ", seed \(.seed)" else "" end) + (if .extra_flags != "" then ", flags: \(.extra_flags)" else "" end)' "$OUT/benchmark.json")"
    echo
    echo "Models: $(jq -r '.models | to_entries | map("\(.key) \(.value)") | join(", ")' "$OUT/benchmark.json")"
    echo
    cat "$OUT/benchmark.md"
  } >> docs/benchmark/history.md
fi
