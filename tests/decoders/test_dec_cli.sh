#!/bin/sh
# test_dec_cli: `evtelem decode` against cantools' decode fixtures (byte for byte), its JSON
# contract against cantools' decodes of the Kelly capture, and its exit statuses.
# usage: test_dec_cli.sh EVTELEM DATA_DIR
set -u
E=$1
D=$2
G=$D/golden/cantools_decode_cli
T=${TMPDIR:-/tmp}/test_dec_cli.$$
mkdir -p "$T"
trap 'rm -rf "$T"' EXIT
fail=0
pass=0

for t in test_decode test_decode_log_format test_decode_muxed_data \
         test_decode_timestamp_absolute test_decode_timestamp_zero \
         test_single_line_decode_log_format; do
    # argv: "cantools decode [--prune] [--single-line] tests/files/dbc/X.dbc"
    set -- $(cat "$G/$t.argv.txt")
    shift 2
    opts=""
    while [ $# -gt 1 ]; do opts="$opts $1"; shift; done
    dbc=$D/dbc/cantools/$(basename "$1")
    # shellcheck disable=SC2086
    "$E" decode $opts --dbc "$dbc" - < "$G/$t.input.txt" > "$T/$t.out"
    if cmp -s "$G/$t.expected.txt" "$T/$t.out"; then
        pass=$((pass + 1))
    else
        echo "FAIL cantools fixture $t:"; diff -u "$G/$t.expected.txt" "$T/$t.out" | head -20
        fail=1
    fi
done
echo "cantools decode fixtures: $pass/6 identical"

# JSON: every line is an object of the contract; Kelly frames agree with cantools.
"$E" decode --json --dbc "$D/dbc/kelly/kls.dbc" "$D/dbc/kelly/sample.log" > "$T/kls.json" || fail=1
python3 - "$T/kls.json" "$D/golden/derived_cantools_decodes.jsonl" <<'PY' || fail=1
import json, sys
ours = [json.loads(l) for l in open(sys.argv[1])]
for o in ours:
    assert set(o) in ({"t", "iface", "id", "message", "signals"}, {"t", "error"}), o
    if "signals" in o:
        assert isinstance(o["t"], float) and isinstance(o["id"], int)
        assert all(isinstance(v, (int, float)) for v in o["signals"].values()), o
want = [json.loads(l) for l in open(sys.argv[2]) if "kls.dbc" in l]
n = 0
for w in want:
    t = float(w["line"][1:w["line"].index(")")])
    match = [o for o in ours if "signals" in o and abs(o["t"] - t) < 1e-7 and o["id"] == w["frame_id"]]
    assert match, w["line"]
    o = match[0]
    assert o["message"] == w["message"], (o, w)
    assert set(o["signals"]) == set(w["decoded"]), (o, w)
    for k, v in w["decoded"].items():
        assert abs(o["signals"][k] - v) <= 1e-9 * max(1, abs(v)), (k, o["signals"][k], v)
    n += 1
print("json contract: %d objects, %d/%d Kelly decodes agree with cantools" % (len(ours), n, len(want)))
assert n == 13
PY

# A message written here, decoded by hand: A (Motorola, bits 7..4 of byte 0x12: 1) and B (bits
# 3..0: 2) listed as cantools lists signals, by start bit counted from the byte's MSB (A 0, B 4:
# A first, though the DBC's start bit of B, 3, is below A's 7, and B comes first in the file);
# C (Intel, signed, the byte 0xFF) is -1, an integer.
printf 'VERSION ""\nBO_ 256 M: 2 X\n SG_ B : 3|4@0+ (1,0) [0|15] "" X\n SG_ A : 7|4@0+ (1,0) [0|15] "" X\n SG_ C : 8|8@1- (1,0) [-128|127] "" X\n' > "$T/hand.dbc"
printf '  vcan0  100   [2]  12 FF\n' | "$E" decode --dbc "$T/hand.dbc" - > "$T/hand.out"
printf '  vcan0  100   [2]  12 FF ::\nM(\n    A: 1,\n    B: 2,\n    C: -1\n)\n' > "$T/hand.want"
cmp -s "$T/hand.want" "$T/hand.out" ||
    { echo "FAIL: the hand-decoded message:"; diff -u "$T/hand.want" "$T/hand.out" | head -12; fail=1; }

# Exit statuses and messages.
"$E" decode > /dev/null 2>&1; [ $? -eq 2 ] || { echo "FAIL: no args should exit 2"; fail=1; }
"$E" decode --bogus x > /dev/null 2>&1; [ $? -eq 2 ] || { echo "FAIL: bad option should exit 2"; fail=1; }
"$E" decode --help | grep -q "EXIT STATUS" || { echo "FAIL: --help"; fail=1; }
printf 'BO_ 1 A: 8 X\n SG_ S : 0|8@1+ (1,0 [0|1] "" X\n' > "$T/bad.dbc"
"$E" decode --dbc "$T/bad.dbc" - < /dev/null 2> "$T/err"; rc=$?
[ $rc -eq 1 ] && grep -q "bad.dbc:2:22: expected ')'" "$T/err" ||
    { echo "FAIL: DBC error message: $(cat "$T/err")"; fail=1; }
"$E" decode --dbc "$T/missing.dbc" - < /dev/null 2> /dev/null; [ $? -eq 1 ] ||
    { echo "FAIL: missing DBC should exit 1"; fail=1; }
# The reference capture from a fresh clone: every line is answered.
"$E" decode --json --obd --dbc "$D/dbc/opendbc/vw_mqb.dbc" "$D/candump/icsim-sample-can.log" > "$T/icsim.json" || fail=1
[ "$(wc -l < "$T/icsim.json")" -eq 6158 ] || { echo "FAIL: icsim JSON lines"; fail=1; }
exit $fail
