//! The fuzz targets on stable Rust, for CI (cargo fuzz needs nightly): replays the corpus, then
//! mutates its entries (bit flips, byte and block changes, insertions, truncation, splicing)
//! with a fixed-seed generator until the time is up. A finding is saved to
//! `fuzz/artifacts/<target>/` and the process exits non-zero.
//!
//! Unlike libFuzzer it has no coverage feedback: it is a bounded random search around the
//! corpus, and the corpus is what libFuzzer runs grow.
//!
//!     fuzz_stable <config|api_calls> <seconds> [seed]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, corpus: &[Vec<u8>], input: &mut Vec<u8>) {
    for _ in 0..1 + rng.below(8) {
        let len = input.len();
        match rng.below(7) {
            0 if len > 0 => input[rng.below(len)] ^= 1 << rng.below(8),
            1 if len > 0 => input[rng.below(len)] = rng.next() as u8,
            2 => {
                let at = rng.below(len + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                input.splice(at..at, bytes);
            }
            3 if len > 1 => input.truncate(rng.below(len)),
            4 if len > 0 => {
                let at = rng.below(len);
                let special = [0u8, 0xff, 0x7f, 0x80, b'=', b'[', b'"', b'\n'];
                input[at] = special[rng.below(special.len())];
            }
            5 if !corpus.is_empty() => {
                let other = &corpus[rng.below(corpus.len())];
                if !other.is_empty() {
                    let from = rng.below(other.len());
                    let to = from + rng.below(other.len() - from + 1);
                    let at = rng.below(len + 1);
                    input.splice(at..at, other[from..to].iter().copied());
                }
            }
            _ if len > 1 => {
                let from = rng.below(len);
                let to = (from + 1 + rng.below(8)).min(len);
                input.drain(from..to);
            }
            _ => input.push(rng.next() as u8),
        }
    }
}

fn run_one(target: &str, input: &[u8]) {
    match target {
        "config" => nmpc_fuzz::config(input),
        "api_calls" => nmpc_fuzz::api_calls(input),
        _ => unreachable!(),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let target = args.get(1).map(String::as_str).unwrap_or("");
    if !matches!(target, "config" | "api_calls") || args.len() < 3 {
        eprintln!("usage: fuzz_stable <config|api_calls> <seconds> [seed]");
        std::process::exit(2);
    }
    let seconds: f64 = args[2].parse().expect("seconds");
    let seed: u64 = args.get(3).map_or(0x9e37_79b9_7f4a_7c15, |s| s.parse().expect("seed"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(root.join("corpus").join(target))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    let corpus: Vec<Vec<u8>> = files.iter().filter_map(|f| std::fs::read(f).ok()).collect();

    let finding = |input: &[u8]| {
        let dir = root.join("artifacts").join(target);
        let _ = std::fs::create_dir_all(&dir);
        let hash = input.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3)
        });
        let path = dir.join(format!("crash-{hash:016x}"));
        let _ = std::fs::write(&path, input);
        eprintln!("FINDING in {target}: input saved to {}", path.display());
        std::process::exit(1);
    };
    let check = |input: &[u8]| {
        if std::panic::catch_unwind(|| run_one(target, input)).is_err() {
            finding(input);
        }
    };

    for input in &corpus {
        check(input);
    }
    let start = Instant::now();
    let mut rng = Rng(seed | 1);
    let mut runs = 0u64;
    let mut input = Vec::new();
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        input.clear();
        if !corpus.is_empty() && rng.below(8) != 0 {
            input.extend_from_slice(&corpus[rng.below(corpus.len())]);
        }
        mutate(&mut rng, &corpus, &mut input);
        check(&input);
        runs += 1;
    }
    println!(
        "fuzz_stable {target}: {} corpus inputs + {runs} mutated inputs in {:.1} s, no finding",
        corpus.len(),
        start.elapsed().as_secs_f64()
    );
}
