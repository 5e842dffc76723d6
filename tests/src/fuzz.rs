//! A small seeded mutation fuzzer that runs on the stable toolchain (`cargo fuzz` needs
//! nightly): the readers of outside data are fed mutants of the shipped files, and every
//! input must be answered (accepted or refused with an error) without a panic and within
//! [`SLOW`]. `tests/tests/fuzz.rs` holds the targets.
//!
//! The case count is `RDV_FUZZ_CASES` (default: the target's fast count, a few thousand, so
//! the normal test run fuzzes too); the mutation seed is `RDV_FUZZ_SEED` (default 1). An
//! input that fails is written to `target/fuzz-failures/<target>/<hash>` and the test fails
//! naming it; moving the file into `tests/fuzz/<target>/` keeps it as a regression input,
//! which every later run replays before fuzzing.

use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The longest one input may take.
pub const SLOW: Duration = Duration::from_secs(1);
/// A case still running after this is a hang: the input is saved and the process aborts.
const HUNG: Duration = Duration::from_secs(20);

/// What a reader made of one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Accepted,
    /// Refused with an error (what the command line turns into exit 2).
    Refused,
}

/// The splitmix64 generator: small, seedable, good enough to pick mutations.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (0 for n = 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

const BYTES: [u8; 8] = [0, 1, 0x7f, 0x80, 0xfe, 0xff, b'9', b'-'];
const WORDS: [u64; 10] = [
    0,
    1,
    u64::MAX,
    u64::MAX / 2,
    1 << 63,
    1 << 32,
    0x7ff8_0000_0000_0000, // NaN
    0x7ff0_0000_0000_0000, // +inf
    0x7fef_ffff_ffff_ffff, // f64::MAX
    3_691_300_659_239_464_046,
];
const NUMBERS: [&str; 18] = [
    "1e308",
    "-1e308",
    "0",
    "-0.0",
    "nan",
    "inf",
    "-inf",
    "1e-320",
    "99999",
    "100001",
    "18446744073709551615",
    "-1",
    "4294967296",
    "1e6",
    "1000001.0",
    "0.5",
    "3",
    "1e9",
];
const LINES: [&str; 12] = [
    "[faults]",
    "[[faults.robot]]",
    "id = 0",
    "id = 4294967295",
    "drop = 1.0",
    "sensing_delay_ticks = 100000",
    "extra_delay_ms = 1e308",
    "[robots.random]",
    "count = 100000",
    "region = [[0.0, 0.0], [1.0, 1.0]]",
    "[[obstacles]]",
    "kind = \"polygon\"",
];

/// One mutant of one of `seeds`: one to four edits; `text` adds edits of numbers and lines.
pub fn mutate(rng: &mut Rng, seeds: &[Vec<u8>], text: bool) -> Vec<u8> {
    let mut d = rng.pick(seeds).clone();
    for _ in 0..1 + rng.below(4) {
        let ops = if text { 14 } else { 9 };
        let op = rng.below(ops);
        edit(rng, &mut d, seeds, op);
    }
    d
}

fn edit(rng: &mut Rng, d: &mut Vec<u8>, seeds: &[Vec<u8>], op: usize) {
    let len = d.len();
    let at = rng.below(len);
    match op {
        0 if len > 0 => d[at] ^= 1 << rng.below(8),
        1 if len > 0 => d[at] = *rng.pick(&BYTES),
        2 if len >= 8 => {
            let at = rng.below(len - 7);
            d[at..at + 8].copy_from_slice(&rng.pick(&WORDS).to_le_bytes());
        }
        3 if len >= 4 => {
            let at = rng.below(len - 3);
            let w = *rng.pick(&WORDS) as u32;
            d[at..at + 4].copy_from_slice(&w.to_le_bytes());
        }
        4 if len > 0 => {
            let n = 1 + rng.below(64.min(len - at));
            d.drain(at..at + n);
        }
        5 if len > 0 => {
            let n = 1 + rng.below(64.min(len - at));
            let copy = d[at..at + n].to_vec();
            let to = rng.below(len);
            d.splice(to..to, copy);
        }
        6 => {
            let n = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            d.splice(at..at, bytes);
        }
        7 => d.truncate(at),
        8 => {
            let other = rng.pick(seeds);
            let from = rng.below(other.len());
            d.truncate(at);
            d.extend_from_slice(&other[from..]);
        }
        9 => replace_number(rng, d),
        10..=12 => edit_lines(rng, d, op),
        13 => {
            let mut lines = lines_of(d);
            let k = rng.below(lines.len() + 1);
            lines.insert(k, rng.pick(&LINES).as_bytes().to_vec());
            *d = lines.join(&b'\n');
        }
        _ => {}
    }
}

/// Replaces one number of the text with an interesting one.
fn replace_number(rng: &mut Rng, d: &mut Vec<u8>) {
    let spans = number_spans(d);
    if spans.is_empty() {
        return;
    }
    let (a, b) = *rng.pick(&spans);
    d.splice(a..b, rng.pick(&NUMBERS).bytes());
}

/// Byte ranges of the numbers in `d` (digits with signs, dots and exponents).
fn number_spans(d: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < d.len() {
        if d[i].is_ascii_digit() {
            let start = if i > 0 && d[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < d.len() && (d[j].is_ascii_alphanumeric() || b".+-_".contains(&d[j])) {
                j += 1;
            }
            spans.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

fn lines_of(d: &[u8]) -> Vec<Vec<u8>> {
    d.split(|b| *b == b'\n').map(<[u8]>::to_vec).collect()
}

fn edit_lines(rng: &mut Rng, d: &mut Vec<u8>, op: usize) {
    let mut lines = lines_of(d);
    if lines.is_empty() {
        return;
    }
    let (i, j) = (rng.below(lines.len()), rng.below(lines.len()));
    match op {
        10 => {
            lines.remove(i);
        }
        11 => {
            let l = lines[i].clone();
            lines.insert(j, l);
        }
        _ => lines.swap(i, j),
    }
    *d = lines.join(&b'\n');
}

/// A reader under test and the inputs it starts from.
pub struct Target<'a> {
    pub name: &'static str,
    pub seeds: Vec<Vec<u8>>,
    /// Add edits of numbers and lines (TOML).
    pub text: bool,
    /// Reads one input; must not panic.
    pub check: &'a (dyn Fn(&[u8]) -> Verdict + Sync),
}

/// What a fuzz run did.
#[derive(Debug, Default)]
pub struct Report {
    pub cases: usize,
    pub accepted: usize,
    pub refused: usize,
    pub regressions: usize,
    pub slowest: Duration,
}

/// `RDV_FUZZ_CASES`, or `fast` when unset.
pub fn cases(fast: usize) -> usize {
    std::env::var("RDV_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(fast)
}

fn fuzz_seed() -> u64 {
    std::env::var("RDV_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1)
}

/// The regression inputs of a target: `tests/fuzz/<name>/*`.
pub fn regressions(name: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = crate::root().join("tests").join("fuzz").join(name);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    files.sort();
    files
        .into_iter()
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

fn fnv(d: &[u8]) -> u64 {
    d.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3)
    })
}

fn save_failure(name: &str, input: &[u8]) -> PathBuf {
    let dir = crate::root()
        .join("target")
        .join("fuzz-failures")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{:016x}", fnv(input)));
    std::fs::write(&p, input).unwrap();
    p
}

/// Aborts the process, saving the input, when one case runs past [`HUNG`].
struct Watchdog {
    started_ms: Arc<AtomicU64>,
    input: Arc<Mutex<Vec<u8>>>,
    done: Arc<AtomicBool>,
}

impl Watchdog {
    fn start(name: &'static str) -> Self {
        let w = Self {
            started_ms: Arc::new(AtomicU64::new(u64::MAX)),
            input: Arc::new(Mutex::new(Vec::new())),
            done: Arc::new(AtomicBool::new(false)),
        };
        let (started, input, done) = (w.started_ms.clone(), w.input.clone(), w.done.clone());
        let origin = Instant::now();
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                let s = started.load(Ordering::Relaxed);
                let now = origin.elapsed().as_millis() as u64;
                if s != u64::MAX && now.saturating_sub(s) > HUNG.as_millis() as u64 {
                    let bytes = input.lock().map(|i| i.clone()).unwrap_or_default();
                    let p = save_failure(name, &bytes);
                    eprintln!("fuzz {name}: an input hung for {HUNG:?}: {}", p.display());
                    std::process::abort();
                }
            }
        });
        w
    }

    fn begin(&self, origin: Instant, input: &[u8]) {
        if let Ok(mut i) = self.input.lock() {
            i.clear();
            i.extend_from_slice(input);
        }
        self.started_ms
            .store(origin.elapsed().as_millis() as u64, Ordering::Relaxed);
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
    }
}

/// Replays the target's regression inputs, then `cases` mutants of its seeds (and of the
/// regressions); fails the test, naming the saved inputs, if any panicked or took longer
/// than [`SLOW`].
pub fn run(target: &Target<'_>, cases: usize) -> Report {
    let regressions = regressions(target.name);
    let mut seeds = target.seeds.clone();
    seeds.extend(regressions.iter().map(|(_, b)| b.clone()));
    assert!(!seeds.is_empty(), "{}: no seeds", target.name);
    let mut report = Report {
        regressions: regressions.len(),
        ..Report::default()
    };
    let mut failures = Vec::new();
    let watchdog = Watchdog::start(target.name);
    let origin = Instant::now();
    let mut rng = Rng::new(fuzz_seed() ^ fnv(target.name.as_bytes()));
    let inputs = regressions
        .into_iter()
        .map(|(_, b)| b)
        .chain(target.seeds.iter().cloned())
        .map(Some)
        .chain((0..cases).map(|_| None));
    for given in inputs {
        let input = given.unwrap_or_else(|| mutate(&mut rng, &seeds, target.text));
        watchdog.begin(origin, &input);
        let t = Instant::now();
        let verdict = std::panic::catch_unwind(AssertUnwindSafe(|| (target.check)(&input)));
        let took = t.elapsed();
        report.slowest = report.slowest.max(took);
        report.cases += 1;
        match verdict {
            Ok(Verdict::Accepted) => report.accepted += 1,
            Ok(Verdict::Refused) => report.refused += 1,
            Err(_) => failures.push(("panicked", save_failure(target.name, &input))),
        }
        if took > SLOW {
            failures.push(("was slow", save_failure(target.name, &input)));
        }
    }
    eprintln!(
        "fuzz {}: {} inputs ({} regression inputs, {} seeds), {} accepted, {} refused, \
         slowest {:.1} ms, {:.1} s in all",
        target.name,
        report.cases,
        report.regressions,
        target.seeds.len(),
        report.accepted,
        report.refused,
        report.slowest.as_secs_f64() * 1e3,
        origin.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "fuzz {}: {} failing inputs (keep them as regressions in tests/fuzz/{}/):\n{}",
        target.name,
        failures.len(),
        target.name,
        failures
            .iter()
            .map(|(what, p)| format!("  {what}: {}", p.display()))
            .collect::<Vec<_>>()
            .join("\n")
    );
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutants_are_reproducible_and_differ_from_their_seed() {
        let seeds = vec![b"a = 1.5\nb = [2, 3]\n".to_vec()];
        let a: Vec<_> = (0..50)
            .scan(Rng::new(7), |r, _| Some(mutate(r, &seeds, true)))
            .collect();
        let b: Vec<_> = (0..50)
            .scan(Rng::new(7), |r, _| Some(mutate(r, &seeds, true)))
            .collect();
        assert_eq!(a, b);
        assert!(a.iter().filter(|m| **m != seeds[0]).count() > 40);
        assert_eq!(number_spans(b"x = -1.5e3, 7"), vec![(4, 10), (12, 13)]);
    }
}
