#!/usr/bin/env bash
# Measures the shipped models as issue 6 asks (README "Measured figures"): for guidance
# weights s in {0.25, 0.5, 0.75, 1.0}, N samples on the bundled cluttered room and on every
# held-out SAMP take (its object, start and end, via `waymark dataset scene`), then success,
# penetrating frames, feet below the floor, foot sliding, PE/RE (the one rule of
# motion/metrics.h, as `generate` reports it) from the reports and FD / APD from `waymark eval`.
# Needs jq. Usage: [SETS="room holdout"] scripts/eval-models.sh [BUILD_DIR] [SAMPLES] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-build}/waymark
N=${2:-10}
STEPS=${3:-10}
SAMP=../shared/data/samp
HOLD="armchair018 chair_mo017 highstool015 lie_down_9 reebokstep022 sofa020 table018"
OUT=out/eval
mkdir -p "$OUT/scenes"
for t in $HOLD; do "$W" -q dataset scene "$SAMP/motions/$t.bvh" -o "$OUT/scenes/$t.json"; done
printf '| s | scene set | samples | success | penetrating frames | frames with feet > 2 cm below the floor | foot sliding (cm/frame) | PE (cm) | RE (°) | FD | APD motion | APD pose |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n'
for s in 0.25 0.5 0.75 1.0; do
  for set in ${SETS:-room holdout}; do
    dir=$OUT/s$s/$set
    rm -rf "$dir"
    mkdir -p "$dir/all"
    if [ $set = room ]; then scenes=examples/cluttered_room/scene.json; else scenes=$(ls $OUT/scenes/*.json); fi
    for sc in $scenes; do
      name=$(basename "$sc" .json)
      [ $set = room ] && name=room
      "$W" -q generate "$sc" -o "$dir/$name" --samples "$N" --steps "$STEPS" --guidance "$s" --seed 1
      for f in "$dir/$name"/sample_*.bvh; do
        b=$(basename "$f" .bvh)
        cp "$f" "$dir/all/${name}_$b.bvh"
        cp "${f%.bvh}.json" "$dir/all/${name}_$b.json"
      done
    done
    stats=$(jq -s '[.[].samples[]] | {n: length, success: (map(select(.success)) | length),
      pen: (map(.pct_frames_penetrating) | add / length), slide: (map(.foot_sliding_cm) | add / length),
      floor: (map(.pct_frames_below_floor) | add / length),
      pe: (map(select(.pe_cm != null) | .pe_cm) | add / length),
      re: (map(select(.re_deg != null) | .re_deg) | add / length)}' "$dir"/*/report.json)
    ev=$("$W" -q eval --reference "$SAMP" --generated "$dir/all" --json)
    jq -rn --argjson a "$stats" --argjson e "$ev" --arg s "$s" --arg set "$set" \
      '"| \($s) | \($set) | \($a.n) | \($a.success * 100 / $a.n | floor) % | \($a.pen * 100 | round / 100) % | \($a.floor * 10 | round / 10) % | \($a.slide * 1000 | round / 1000) | \($a.pe * 10 | round / 10) | \($a.re * 10 | round / 10) | \($e.generated.fd * 10 | round / 10) | \($e.generated.apd_motion * 100 | round / 100) | \($e.generated.apd_pose * 100 | round / 100) |"'
  done
done
