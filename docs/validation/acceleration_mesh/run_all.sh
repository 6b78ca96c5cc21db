#!/bin/sh
# nice sh docs/validation/acceleration_mesh/run_all.sh OUTDIR: every run of the odd-moduli
# comparison (checkpointed: rerun to resume), then `oddmem compare` per pair.
out=${1:-$TMPDIR/i13m/odd}
mkdir -p "$out"
d=$(dirname "$0")
for name in Kodd_16_plain Kodd_16_acc Kodd_16_acchalf Aodd_16_plain Aodd_16_acc Aodd_16_acchalf \
            Kodd_32_acc Aodd_32_acc Kodd_32_plain Aodd_32_plain Aodd_32_accsmall Kodd_32_accsmall; do
  if [ -f "$out/$name.h5" ]; then flag=--resume; else flag=; fi
  python -m oddmem.cli run "$d/$name.toml" --out "$out/$name.h5" --quiet $flag || echo "$name: exit $?"
done
for odd in Kodd Aodd; do
  for pair in "16_plain 16_acc" "16_plain 16_acchalf" "16_acc 16_acchalf" "32_plain 32_accsmall"; do
    set -- $pair
    python -m oddmem.cli compare "$out/${odd}_$1.h5" "$out/${odd}_$2.h5" --json > "$out/cmp_${odd}_$1_$2.json"
  done
done
python "$d/summarise.py" "$out"/cmp_*.json
