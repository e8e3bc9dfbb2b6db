#!/usr/bin/env bash
# Regenerate curricula/generated/ from the final environments in curricula/final/
# (tests/curriculum/test_generate.py checks that the committed files are what this writes).
set -euo pipefail
cd "$(dirname "$0")/.."
for task in push pick_and_place; do
  for strategy in add grow ramp; do
    coher-kit curriculum generate "curricula/final/$task.yaml" --out "curricula/generated/${task}_$strategy.yaml" --strategy "$strategy"
  done
done
