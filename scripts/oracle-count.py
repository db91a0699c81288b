"""How many tests compare with an outside oracle, per crate, at a git revision: a test counts
when it (or a helper it calls, two levels deep, within its crate) reads a fixture we did not
write (tests/fixtures/torch, scipy, stats, oracles) or an outside package or reader (torch,
Stable-Baselines3, Gymnasium, scipy, VTK, Chromium, safetensors.numpy, the gif and png
decoders, hashlib). A rough count by text, not a proof: `python3 scripts/oracle-count.py REV`."""
import re, subprocess, sys, collections
import os
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
rev = sys.argv[1]
files = subprocess.run(["git", "ls-tree", "-r", "--name-only", rev], capture_output=True, text=True, cwd=ROOT).stdout.split()
show = lambda f: subprocess.run(["git", "show", f"{rev}:{f}"], capture_output=True, text=True, cwd=ROOT).stdout
RUST_TOK = ["gif::DecodeOptions", "png::Decoder", "fixtures/torch", "fixtures/scipy", "fixtures/stats", "fixtures/oracles", "torch/", "scipy/", "INDEX.json"]
PY_TOK = ["torch", "stable_baselines3", "gymnasium", "scipy", "vtk", "chromium", "load_file", "safetensors.numpy", "hashlib", "np.loadtxt", "numpy.loadtxt"]

def rust_fns(src):
    # (name, is_test, body) by splitting at top-level-ish fn starts
    out = []
    for m in re.finditer(r"(#\[test\]\s*(?:#\[[^\]]*\]\s*)*)?(?:pub(?:\(crate\))? )?fn (\w+)", src):
        out.append((m.start(), m.group(2), bool(m.group(1))))
    res = []
    for k, (st, name, t) in enumerate(out):
        end = out[k + 1][0] if k + 1 < len(out) else len(src)
        res.append((name, t, src[st:end]))
    return res

def py_fns(src):
    out = [(m.start(), m.group(1)) for m in re.finditer(r"^def (\w+)", src, re.M)]
    res = []
    for k, (st, name) in enumerate(out):
        end = out[k + 1][0] if k + 1 < len(out) else len(src)
        res.append((name, name.startswith("test_"), src[st:end]))
    return res

count = collections.Counter(); total = collections.Counter()
by_crate = collections.defaultdict(list)
for f in files:
    if f.endswith(".rs") and f.startswith("crates/"):
        by_crate[f.split("/")[1]].append((rust_fns(show(f)), RUST_TOK))
    elif f.startswith("python/tests/") and f.endswith(".py"):
        by_crate["python"].append((py_fns(show(f)), PY_TOK))
for crate, items in by_crate.items():
    helpers = set()
    for fns, toks in items:
        helpers |= {n for n, t, b in fns if not t and any(x in b for x in toks)}
    for _ in range(2):
        for fns, toks in items:
            helpers |= {n for n, t, b in fns if not t and any(re.search(r"\b" + h + r"\(", b) for h in helpers)}
    for fns, toks in items:
        for n, t, b in fns:
            if not t:
                continue
            total[crate] += 1
            if any(x in b for x in toks) or any(re.search(r"\b" + h + r"\(", b) for h in helpers):
                count[crate] += 1
for c in sorted(total):
    print(f"{c}: {count[c]} of {total[c]}")
print("all:", sum(count.values()), "of", sum(total.values()))
