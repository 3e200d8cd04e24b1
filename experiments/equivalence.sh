#!/usr/bin/env bash
# Same seed, same bytes: runs `t2lm generate` (three decodings), `t2lm evaluate` (single action + long term) and
# the text-following protocol with the code of the checkout TREE into OUT, so that two checkouts (before and after
# a refactor) can be compared file by file (cmp / md5sum). Needs data/starter in DATA (default ./data).
#   bash experiments/equivalence.sh TREE OUT [DATA] [PROMPTS]
set -u
tree=$1; out=$2; data=${3:-$PWD/data}; prompts=${4:-$PWD/experiments/text_following/heldout.json}
rm -rf "$out"; mkdir -p "$out"
cd "$tree"
export PYTHONPATH="$tree"
for method in concat blend independent; do
  /usr/bin/time -f "%e s generate $method" python3 -m t2lm_jax.cli generate --text="a person raises both arms up high." --length=60 --text="the person walks forward." --length=100 --text="a person does two deep squats." --length=80 --method=$method --seed=3 --out=$out/gen_$method > $out/gen_$method.log 2>&1
done
/usr/bin/time -f "%e s evaluate" python3 -m t2lm_jax.cli evaluate --data="$data/starter" --evaluator=starter --replications=2 --streams=8 --mm_texts=2 --out=$out/eval > $out/eval.log 2>&1
/usr/bin/time -f "%e s families" python3 -m t2lm_jax.cli evaluate --protocol=families --prompts="$prompts" --seeds=0 --out=$out/families > $out/families.log 2>&1
echo done
