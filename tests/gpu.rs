//! GPU building blocks against CPU references, on whatever adapter wgpu
//! finds (CI: lavapipe, installed by `.ci/run`, which sets
//! CHAN_REQUIRE_GPU=1 so a missing adapter fails there instead of skipping).

use chan::gpu::{scan::Scan, sort::CountingSort, Gpu};
use proptest::prelude::*;
use std::sync::OnceLock;

fn gpu() -> Option<&'static Gpu> {
    static GPU: OnceLock<Option<Gpu>> = OnceLock::new();
    GPU.get_or_init(|| match Gpu::new() {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.describe());
            Some(g)
        }
        Err(e) if std::env::var_os("CHAN_REQUIRE_GPU").is_some() => panic!("{e}"),
        Err(e) => {
            eprintln!("GPU tests skipped: {e}");
            None
        }
    })
    .as_ref()
}

/// A small deterministic generator (xorshift), so large inputs are cheap.
fn values(n: usize, seed: u64, below: u32) -> Vec<u32> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % below as u64) as u32
        })
        .collect()
}

fn cpu_exclusive(v: &[u32]) -> Vec<u32> {
    let mut acc = 0u32;
    v.iter()
        .map(|&x| {
            let out = acc;
            acc = acc.wrapping_add(x);
            out
        })
        .collect()
}

/// Sizes around the workgroup (256), multi-level ones, and one above
/// 65,535 workgroups (the dispatch's per-dimension limit).
#[test]
fn prefix_sum_matches_the_cpu() {
    let Some(g) = gpu() else { return };
    let scan = Scan::new(g);
    for (k, &n) in [
        1usize,
        7,
        255,
        256,
        257,
        1000,
        65_536 + 3,
        256 * 65_535 + 1_000,
    ]
    .iter()
    .enumerate()
    {
        let v = values(n, 11 + k as u64, 16);
        assert_eq!(scan.exclusive(g, &v), cpu_exclusive(&v), "n = {n}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn prefix_sum_random(v in prop::collection::vec(0u32..1000, 0..5000)) {
        if let Some(g) = gpu() {
            prop_assert_eq!(Scan::new(g).exclusive(g, &v), cpu_exclusive(&v));
        }
    }
}

/// The sort gives the CPU's stable order by cell, and each cell's end.
#[test]
fn counting_sort_matches_a_stable_cpu_sort() {
    let Some(g) = gpu() else { return };
    let sort = CountingSort::new(g);
    for (k, &(n, cells)) in [
        (1usize, 1u32),
        (100, 7),
        (257, 1000),
        (100_000, 4_096),
        (1_000_003, 70_001),
    ]
    .iter()
    .enumerate()
    {
        let keys = values(n, 101 + k as u64, cells);
        let got = sort.sort(g, &keys, cells).unwrap();
        let mut expect: Vec<u32> = (0..n as u32).collect();
        expect.sort_by_key(|&i| keys[i as usize]);
        assert_eq!(got.order, expect, "n = {n}, cells = {cells}");
        let mut end = 0u32;
        for c in 0..cells {
            end += keys.iter().filter(|&&key| key == c).count() as u32;
            if c % 997 == 0 || c + 1 == cells {
                assert_eq!(got.ends[c as usize], end, "cell {c}");
            }
        }
    }
}

/// A buffer larger than the device allows is a message with the numbers.
#[test]
fn too_big_is_a_message() {
    let Some(g) = gpu() else { return };
    let e = g
        .check_size("the particles", u64::MAX)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the particles needs") && e.contains("this GPU allows"),
        "{e}"
    );
}
