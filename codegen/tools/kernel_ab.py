#!/usr/bin/env python3
"""A/B timing of one generated kernel at two commits, side by side in one process.

Usage (from the workspace root):
    python3 codegen/tools/kernel_ab.py OLD_REV NEW_REV [OUT_DIR]

Takes `EndEffectorTracking::stage_gradient` (the MUAV end-effector cost (6.8)/(6.10) as the
fused stage kernel) from `generated/terms/manipulator.rs` at the two revisions, writes both into
one standalone Rust file (`#[inline(never)]`, no dependencies), checks they agree to 1e-12 on
64 random inputs, compiles it with `rustc -C opt-level=3` and runs it: CALLS calls (env, default
200000) per kernel and round, 21 rounds alternating which goes first; prints the medians and the
median of the per-round ratios NEW/OLD. Run it with OLD_REV = NEW_REV for the noise floor (A/A).
For instructions, run the binary under `valgrind --tool=callgrind` with e.g. CALLS=10000.
"""
import os
import subprocess
import sys

FILE = "generated/terms/manipulator.rs"
TYPE = "EndEffectorTracking"


def kernel(rev, fname):
    s = subprocess.run(["git", "show", f"{rev}:{FILE}"], check=True, capture_output=True, text=True).stdout
    i = s.index(f"impl {TYPE} {{")
    j = s.index("    pub fn " + fname + "(", i)
    e = s.index("\n    }\n", j) + 7
    return s[j:e].replace("    pub fn", "    #[inline(never)]\n    pub fn", 1)


MAIN = r"""
fn inputs(k: usize) -> ([f64; 5], [f64; 22]) {
    let mut s = 0x9e3779b97f4a7c15u64 ^ (k as u64);
    let mut r = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut x = [0.0; 5];
    let mut p = [0.0; 22];
    x.iter_mut().for_each(|v| *v = r());
    p.iter_mut().for_each(|v| *v = r());
    (x, p)
}

fn main() {
    let calls: usize = std::env::var("CALLS").ok().and_then(|s| s.parse().ok()).unwrap_or(200_000);
    const ROUNDS: usize = 21;
    let sets: Vec<([f64; 5], [f64; 22])> = (0..64).map(inputs).collect();
    // Same numbers (to rounding).
    for (x, p) in &sets {
        let (mut a, mut b) = ([0.0; 5], [0.0; 5]);
        before::stage_gradient(0.0, x, &[], p, &[], &[], &mut a, &mut []);
        after::stage_gradient(0.0, x, &[], p, &[], &[], &mut b, &mut []);
        for (u, v) in a.iter().zip(&b) {
            assert!((u - v).abs() <= 1e-12 * u.abs().max(1.0), "{a:?} vs {b:?}");
        }
    }
    let time = |f: fn(f64, &[f64; 5], &[f64; 0], &[f64; 22], &[f64; 0], &[f64; 0], &mut [f64; 5], &mut [f64; 0])| {
        let mut out = [0.0; 5];
        let start = Instant::now();
        for k in 0..calls {
            let (x, p) = &sets[k & 63];
            f(0.0, black_box(x), &[], black_box(p), &[], &[], &mut out, &mut []);
            black_box(&out);
        }
        start.elapsed().as_nanos() as f64 / calls as f64
    };
    let (mut tb, mut ta, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..ROUNDS {
        let (b, a) = if r % 2 == 0 {
            let b = time(before::stage_gradient);
            (b, time(after::stage_gradient))
        } else {
            let a = time(after::stage_gradient);
            (time(before::stage_gradient), a)
        };
        tb.push(b);
        ta.push(a);
        ratio.push(a / b);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[v.len() / 2]
    };
    println!(
        "EndEffectorTracking::stage_gradient, {calls} calls x {ROUNDS} alternating rounds: before {:.1} ns, after {:.1} ns per call (medians); median of per-round ratios after/before {:.3}",
        med(&mut tb),
        med(&mut ta),
        med(&mut ratio)
    );
}
"""


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    old, new = sys.argv[1], sys.argv[2]
    out = sys.argv[3] if len(sys.argv) > 3 else "/tmp/kernel_ab"
    os.makedirs(out, exist_ok=True)
    src = ["#![allow(clippy::all, unused)]", "use std::hint::black_box;", "use std::time::Instant;"]
    for name, rev in (("before", old), ("after", new)):
        src.append(f"mod {name} {{")
        src.append(kernel(rev, "stage_gradient"))
        src.append("}")
    path = os.path.join(out, "kernels.rs")
    with open(path, "w") as f:
        f.write("\n".join(src) + "\n" + MAIN)
    exe = os.path.join(out, "kernel_ab")
    subprocess.run(["rustc", "--edition", "2021", "-C", "opt-level=3", "-C", "debuginfo=1", path, "-o", exe], check=True)
    subprocess.run([exe], check=True)


if __name__ == "__main__":
    main()
