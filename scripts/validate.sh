#!/usr/bin/env bash
# Reproduces the figures of VALIDATION.md. Usage: scripts/validate.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/validation}
# The measured series ship in data/; SLIDEWAVE_DATA points elsewhere.
D=${SLIDEWAVE_DATA:-data}/dam_break
SW=./target/release/slidewave
cargo build --release
mkdir -p "$OUT"
# Martin & Moyce at three resolutions (a = 1 m: T = t·sqrt(2g), τ = t·sqrt(g)).
for dx in 0.04 0.02 0.01; do
  $SW run scenes/dam_break_martin_moyce.ron --dx $dx --out "$OUT/mm_$dx" --quiet
  $SW compare "$OUT/mm_$dx" --data "$D/martin_moyce_1952_n2-2_front.csv" --column Z --sim-file front.csv --sim-column front --time-scale 4.429446918 --fit-lag
  $SW compare "$OUT/mm_$dx" --data "$D/martin_moyce_1952_n2-2_residual_height.csv" --column eta --sim-file front.csv --sim-column column --time-scale 3.132091953 --value-scale 0.5 --fit-lag
done
$SW run scenes/dam_break_koshizuka_oka.ron --out "$OUT/ko" --quiet
$SW compare "$OUT/ko" --data "$D/koshizuka_oka_1996_front.csv" --column Z --sim-file front.csv --sim-column front --time-scale 4.429446918 --fit-lag
$SW compare "$OUT/ko" --data "$D/koshizuka_oka_1996_residual_height.csv" --column H --sim-file front.csv --sim-column column --time-scale 4.429446918 --value-scale 0.5 --fit-lag
# The paper's case against Ritter (T = t·sqrt(g/H) = 9.9045 t, Z = x/H = 10 x).
$SW run scenes/dam_break_paper.ron --out "$OUT/paper" --quiet
$SW compare "$OUT/paper" --data data/ritter_front_L2_H0.1.csv --column Z --sim-file front.csv --sim-column front --time-scale 9.904544412 --value-scale 10
# Heinrich at two resolutions.
for s in heinrich_submarine heinrich_aerial; do
  for dx in 0.036 0.027; do
    $SW run scenes/$s.ron --dx $dx --end-time 3 --out "$OUT/${s}_$dx" --quiet
    $SW plot "$OUT/${s}_$dx" > /dev/null
  done
done
