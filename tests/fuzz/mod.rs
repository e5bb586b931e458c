//! A seeded mutator for the loader fuzz tests: byte-level damage, JSON-aware edits (type
//! swaps, deleted keys, huge and NaN-like numbers, deep nesting), TOML line edits and
//! safetensors header edits. Hand-rolled so every case replays from one integer seed:
//! `METAEXPLORE_FUZZ_SEED=S METAEXPLORE_FUZZ_ITERS=1` reruns the case a failure names.
#![allow(dead_code)]

use serde_json::{json, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// splitmix64: tiny, fast, and the same on every platform.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// Cases per loader: `METAEXPLORE_FUZZ_ITERS`, default 300 (the suite stays well under a
/// minute in a debug build; CI can raise it for a longer run).
pub fn iters() -> u64 {
    std::env::var("METAEXPLORE_FUZZ_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300)
}

/// First case seed: `METAEXPLORE_FUZZ_SEED`, default fixed so CI is reproducible.
pub fn base_seed() -> u64 {
    std::env::var("METAEXPLORE_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5EED)
}

/// Strings that parsers tend to mishandle, spliced into text at random.
#[rustfmt::skip]
const TOKENS: &[&str] = &[
    "NaN", "-Infinity", "Infinity", "1e999", "-1e999", "18446744073709551616",
    "-9223372036854775809", "-1", "0", "null", "true", "[]", "{}", "\"\"", "\"\\u0000\"",
    "\"\\ud800\"", "\u{feff}", "\u{0}", "1.5", ",", ":", "\"", "[", "{", "]", "}", "\n", "=",
];

/// Values swapped in for any JSON node (`"__NAN__"` etc. become bare tokens after printing).
fn odd_value(rng: &mut Rng) -> Value {
    match rng.below(16) {
        0 => Value::Null,
        1 => json!(true),
        2 => json!(0),
        3 => json!(-1),
        4 => json!(u64::MAX),
        5 => json!(i64::MIN),
        6 => json!(1e308),
        7 => json!(-0.5),
        8 => json!(""),
        9 => json!("x".repeat(rng.below(2000))),
        10 => json!([]),
        11 => json!({}),
        12 => json!([null, 1, "a"]),
        13 => json!("__NAN__"),
        14 => json!("__INF__"),
        _ => nested(1 + rng.below(300)),
    }
}

fn nested(depth: usize) -> Value {
    (0..depth).fold(json!(1), |v, _| json!([v]))
}

/// Every node of a JSON tree, as a path of object keys / array indices.
fn paths(v: &Value, here: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    out.push(here.clone());
    match v {
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| {
            here.push(json!(i));
            paths(x, here, out);
            here.pop();
        }),
        Value::Object(o) => o.iter().for_each(|(k, x)| {
            here.push(json!(k));
            paths(x, here, out);
            here.pop();
        }),
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |v, k| match k {
        Value::String(k) => &mut v[k.as_str()],
        k => &mut v[k.as_u64().unwrap() as usize],
    })
}

/// One structural edit of a JSON value: a node replaced by another type, a key or element
/// deleted, an element duplicated, a container emptied, two siblings swapped.
pub fn json_edit(v: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    paths(v, &mut Vec::new(), &mut all);
    let path = rng.pick(&all).clone();
    let node = at(v, &path);
    match (rng.below(5), node) {
        (1, Value::Object(o)) if !o.is_empty() => {
            let k = o.keys().nth(rng.below(o.len())).unwrap().clone();
            o.remove(&k);
        }
        (1 | 2, Value::Array(a)) if !a.is_empty() => {
            let i = rng.below(a.len());
            if rng.below(2) == 0 {
                a.remove(i);
            } else {
                let x = a[i].clone();
                a.insert(rng.below(a.len() + 1), x);
            }
        }
        (3, Value::Array(a)) if a.len() > 1 => {
            let (i, j) = (rng.below(a.len()), rng.below(a.len()));
            a.swap(i, j);
        }
        (4, n @ (Value::Array(_) | Value::Object(_))) => {
            *n = if n.is_array() { json!([]) } else { json!({}) };
        }
        (_, n) => *n = odd_value(rng),
    }
}

/// Prints a JSON value, turning the NaN placeholders into the bare tokens Python writes.
pub fn print_json(v: &Value) -> Vec<u8> {
    serde_json::to_string(v)
        .unwrap()
        .replace("\"__NAN__\"", "NaN")
        .replace("\"__INF__\"", "-Infinity")
        .into_bytes()
}

/// Damage that needs no knowledge of the format.
pub fn byte_edit(b: &mut Vec<u8>, rng: &mut Rng) {
    let n = b.len();
    let pos = |rng: &mut Rng| rng.below(n + 1);
    match rng.below(9) {
        0 => b.truncate(pos(rng)),
        1 if n > 0 => {
            let i = rng.below(n);
            b[i] ^= 1 << rng.below(8);
        }
        2 if n > 0 => {
            let i = rng.below(n);
            b[i] = rng.next() as u8;
        }
        3 => {
            let i = pos(rng);
            let extra: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
            b.splice(i..i, extra);
        }
        4 => {
            let i = pos(rng);
            let j = (i + 1 + rng.below(64)).min(n);
            b.drain(i..j.max(i));
        }
        5 => {
            let i = pos(rng);
            b.splice(i..i, rng.pick(TOKENS).bytes());
        }
        6 => {
            let i = pos(rng);
            let j = (i + rng.below(8)).min(n);
            b.splice(i..j, rng.pick(TOKENS).bytes());
        }
        7 => {
            let i = pos(rng);
            let j = (i + rng.below(128)).min(n);
            let chunk = b[i..j].to_vec();
            b.splice(i..i, chunk);
        }
        _ => {
            let d = 1 + rng.below(5000);
            let mut nest = vec![b'['; d];
            nest.extend(std::iter::repeat_n(b']', rng.below(d + 1)));
            let i = pos(rng);
            b.splice(i..i, nest);
        }
    }
}

/// Whole-file replacements: empty, plain random bytes, a lone odd value.
fn replacement(rng: &mut Rng) -> Vec<u8> {
    match rng.below(3) {
        0 => Vec::new(),
        1 => (0..rng.below(512)).map(|_| rng.next() as u8).collect(),
        _ => print_json(&odd_value(rng)),
    }
}

/// A mutated JSON file: mostly structural edits (the parser accepts them and the typed
/// checks must catch them), some byte damage, a few whole-file replacements.
pub fn mutate_json(valid: &[u8], rng: &mut Rng) -> Vec<u8> {
    let roll = rng.below(20);
    if roll == 0 {
        return replacement(rng);
    }
    let mut v: Value = serde_json::from_slice(valid).expect("the seed file is JSON");
    let edits = 1 + rng.below(3);
    for _ in 0..edits {
        json_edit(&mut v, rng);
    }
    let mut out = print_json(&v);
    if roll < 6 {
        byte_edit(&mut out, rng);
    }
    out
}

/// Plain bytes: byte damage only (TSV, anything not JSON).
pub fn mutate_bytes(valid: &[u8], rng: &mut Rng) -> Vec<u8> {
    if rng.below(20) == 0 {
        return replacement(rng);
    }
    let mut out = valid.to_vec();
    for _ in 0..1 + rng.below(3) {
        byte_edit(&mut out, rng);
    }
    out
}

/// Values a TOML key may be given instead of its own.
#[rustfmt::skip]
const TOML_VALUES: &[&str] = &[
    "nan", "inf", "-inf", "-1", "0", "1e400", "9223372036854775808", "-9223372036854775809",
    "\"text\"", "[]", "[1, \"a\"]", "{}", "{ x = 1 }", "true", "1979-05-27T07:32:00Z", "'''",
    "\"\\u0000\"", "0.5", "1e-320", "", "\"objects\"", "\"file\"", "\"minilm\"", "\"dir\"",
];

/// A mutated TOML file: a value replaced, a line deleted, duplicated or renamed, a stray
/// table header, or byte damage.
pub fn mutate_toml(valid: &[u8], rng: &mut Rng) -> Vec<u8> {
    if rng.below(20) == 0 {
        return replacement(rng);
    }
    let text = String::from_utf8_lossy(valid);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for _ in 0..1 + rng.below(3) {
        let n = lines.len().max(1);
        let i = rng.below(n).min(lines.len().saturating_sub(1));
        match rng.below(8) {
            0..=2 if !lines.is_empty() => {
                if let Some((k, _)) = lines[i].split_once('=') {
                    lines[i] = format!("{k}= {}", rng.pick(TOML_VALUES));
                }
            }
            3 if !lines.is_empty() => {
                lines.remove(i);
            }
            4 if !lines.is_empty() => {
                let l = lines[i].clone();
                lines.insert(rng.below(lines.len() + 1), l);
            }
            5 if !lines.is_empty() => lines[i] = format!("x{}", lines[i]),
            6 => {
                let h = rng.pick(&["[train]", "[model]", "[[data]]", "[sos.x]", "[", "seed = 1"]);
                lines.insert(rng.below(lines.len() + 1), h.to_string());
            }
            _ => {
                let mut b = lines.join("\n").into_bytes();
                byte_edit(&mut b, rng);
                lines = String::from_utf8_lossy(&b)
                    .lines()
                    .map(str::to_string)
                    .collect();
            }
        }
    }
    lines.join("\n").into_bytes()
}

/// A safetensors file (`u64` header length, JSON header, data) with its header edited by
/// `edit` and re-framed.
pub fn edit_header(valid: &[u8], edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let n = u64::from_le_bytes(valid[..8].try_into().unwrap()) as usize;
    let mut h: Value = serde_json::from_slice(&valid[8..8 + n]).unwrap();
    edit(&mut h);
    let h = print_json(&h);
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&h);
    out.extend_from_slice(&valid[8 + n..]);
    out
}

/// A mutated safetensors file: the header edited as JSON (its `__metadata__.config` too,
/// itself JSON), the length prefix forged, or bytes damaged.
pub fn mutate_safetensors(valid: &[u8], rng: &mut Rng) -> Vec<u8> {
    match rng.below(10) {
        0..=3 => edit_header(valid, |h| json_edit(h, rng)),
        4 | 5 => edit_header(valid, |h| {
            let cfg = &mut h["__metadata__"]["config"];
            match cfg
                .as_str()
                .and_then(|s| serde_json::from_str::<Value>(s).ok())
            {
                Some(mut c) => {
                    json_edit(&mut c, rng);
                    *cfg = Value::String(String::from_utf8(print_json(&c)).unwrap());
                }
                None => json_edit(h, rng),
            }
        }),
        6 => {
            let mut out = valid.to_vec();
            let n = u64::from_le_bytes(valid[..8].try_into().unwrap());
            let forged = *rng.pick(&[0, 1, n - 1, n + 1, u64::MAX, 1 << 40]);
            out[..8].copy_from_slice(&forged.to_le_bytes());
            out
        }
        _ => mutate_bytes(valid, rng),
    }
}

/// Runs `load` on `iters()` mutations of the `seeds` (valid files), each written to
/// `file_name` in a temporary folder. Every case must return `Ok` or an `Err` whose message
/// names the file; a panic or a nameless error fails the test with the seed that replays it
/// and a copy of the input under `CARGO_TARGET_TMPDIR`.
pub fn fuzz(
    name: &str,
    file_name: &str,
    seeds: &[Vec<u8>],
    mutate: fn(&[u8], &mut Rng) -> Vec<u8>,
    load: impl Fn(&Path) -> Result<(), String>,
) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(file_name);
    for s in seeds {
        std::fs::write(&path, s).unwrap();
        if let Err(e) = load(&path) {
            panic!("{name}: the valid seed file fails to load: {e}");
        }
    }
    let (mut failures, mut loaded) = (Vec::new(), 0);
    let start = base_seed();
    for seed in start..start + iters() {
        let mut rng = Rng::new(seed);
        let valid: &Vec<u8> = rng.pick(seeds);
        let input = mutate(valid, &mut rng);
        std::fs::write(&path, &input).unwrap();
        let what = match catch_unwind(AssertUnwindSafe(|| load(&path))) {
            Ok(Ok(())) => {
                loaded += 1;
                continue;
            }
            Ok(Err(msg)) if msg.contains(file_name) => continue,
            Ok(Err(msg)) => format!("error does not name {file_name}: {msg}"),
            Err(p) => {
                let msg = p.downcast_ref::<String>().cloned();
                let msg = msg.or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
                format!("panicked: {}", msg.unwrap_or_default())
            }
        };
        let saved = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{name}-{seed}"));
        std::fs::write(&saved, &input).unwrap();
        let first = what.lines().next().unwrap_or("").to_string();
        failures.push(format!("  seed {seed} ({}): {first}", saved.display()));
        if failures.len() >= 5 {
            break;
        }
    }
    // How many mutants still load: a mutator that only ever breaks the syntax tests little.
    eprintln!("{name}: {} cases, {loaded} loaded", iters());
    assert!(
        failures.is_empty(),
        "{name}: failing cases (replay one with METAEXPLORE_FUZZ_SEED=<seed> \
         METAEXPLORE_FUZZ_ITERS=1):\n{}",
        failures.join("\n")
    );
}
