#!/bin/sh
# Seeds for both targets: the examples, the bad scripts, fuzz/seeds/, and
# long single lines too big to commit (a span past column 65,535 once made
# the renderer panic). Run from fuzz/: `sh seed.sh`, then
#   cargo +nightly fuzz run check corpus/check -- -dict=chan.dict -max_len=131072
#   cargo +nightly fuzz run geometry corpus/geometry -- -dict=chan.dict
# (`cargo fuzz build -O` builds with other flags than `cargo fuzz run`, which
# then rebuilds everything: either use `run` alone, or run the binaries that
# `build -O` left in target/x86_64-unknown-linux-gnu/release/ directly.)
set -e
for t in check geometry; do
    mkdir -p corpus/$t
    cp ../examples/*.chan seeds/*.chan corpus/$t/
done
cp ../tests/bad/* corpus/check/
python3 - <<'PY'
long = {
    "long_case_name": "case " + "a" * 70000,
    "long_braces": "channel " + "{" * 70000,
    "long_blanks": "case a\ndimensions 2\n" + " " * 70000 + "densty 1\n",
}
for name, text in long.items():
    with open(f"corpus/check/{name}.chan", "w") as f:
        f.write(text)
PY
