//! Mutations of a well-formed input, the way a hostile user or a damaged disk changes it:
//! numbers replaced by extreme values, tokens and lines deleted, duplicated or swapped, a
//! nesting 100 000 levels deep inserted, bytes flipped, files truncated. Every choice comes from one [`SplitMix64`] stream, so input k of a
//! seed is the same on every machine.

pub use cueing::qp::random::SplitMix64;

/// Values that break naive numeric code: non-finite, huge, tiny, negative, integer extremes.
pub const HOSTILE_NUMBERS: [&str; 22] = [
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1.8e308",
    "-1.8e308",
    "0",
    "-0.0",
    "-1",
    "1e-300",
    "4.9e-324",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "1e7",
    "3.15e7",
    "1e12",
    "1e9",
    "1e6",
    "0.0001",
    "100000",
];

/// Text fragments that break parsers: quotes, brackets, separators, control bytes (raw, and
/// as a TOML escape: a terminal escape sequence in a name), a C1 control.
const HOSTILE_TOKENS: [&str; 19] = [
    "\"",
    "[",
    "]",
    "{",
    "}",
    "=",
    ",",
    "\n",
    "\0",
    "../../",
    "/",
    "..",
    "@",
    ":",
    "\u{feff}",
    "é",
    "\u{1b}[2J",
    "\\u001b[2J",
    "\u{9b}",
];

/// Levels of a deep nesting (see [`deep_nesting`]): far past any format's own depth, as deep
/// as a parser that recurses once per level cannot go on a thread's stack.
pub const DEEP_LEVELS: usize = 100_000;

/// A balanced nesting [`DEEP_LEVELS`] deep, as one line: XML elements, TOML arrays or TOML
/// inline tables (each format's parser refuses the others' quickly).
fn deep_nesting(rng: &mut SplitMix64) -> String {
    let n = DEEP_LEVELS;
    match rng.below(3) {
        0 => format!("<x>{}{}</x>\n", "<x>".repeat(n - 1), "</x>".repeat(n - 1)),
        1 => format!("deep = {}1{}\n", "[".repeat(n), "]".repeat(n)),
        _ => format!("deep = {}1{}\n", "{ a = ".repeat(n / 2), "}".repeat(n / 2)),
    }
}

/// Byte ranges of the numbers in `text` (an optional sign, digits, `.`, exponent).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || ((b[i] == b'-' || b[i] == b'+') && b.get(i + 1).is_some_and(|c| c.is_ascii_digit()));
        // a number, not the tail of an identifier like `iso3888`
        if starts && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let s = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit()
                    || b[i] == b'.'
                    || b[i] == b'e'
                    || b[i] == b'E'
                    || ((b[i] == b'-' || b[i] == b'+') && matches!(b[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// One to three text mutations of `text`.
pub fn mutate_text(text: &str, rng: &mut SplitMix64) -> String {
    let mut s = text.to_string();
    for _ in 0..1 + rng.below(3) {
        s = mutate_once(&s, rng);
    }
    s
}

fn mutate_once(s: &str, rng: &mut SplitMix64) -> String {
    let lines: Vec<&str> = s.split_inclusive('\n').collect();
    match rng.below(10) {
        // the most telling: a number replaced by a hostile value (several times weighted)
        0..=4 => {
            let nums = numbers(s);
            if nums.is_empty() {
                return s.to_string();
            }
            let (a, b) = *rng.pick(&nums);
            let v = if rng.below(4) == 0 {
                // a random finite value of any magnitude
                let mag = 10f64.powi(rng.below(40) as i32 - 20);
                format!("{}", rng.next_signed() * mag)
            } else {
                rng.pick(&HOSTILE_NUMBERS).to_string()
            };
            format!("{}{v}{}", &s[..a], &s[b..])
        }
        5 => {
            // delete a line
            let k = rng.below(lines.len());
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| *l)
                .collect()
        }
        6 => {
            // duplicate a line
            let k = rng.below(lines.len());
            let mut out = String::new();
            for (i, l) in lines.iter().enumerate() {
                out.push_str(l);
                if i == k {
                    out.push_str(l);
                }
            }
            out
        }
        7 if rng.below(8) == 0 => {
            // a deep nesting between two lines (where it keeps the file well-formed)
            let k = rng.below(lines.len() + 1);
            let mut out: String = lines[..k].concat();
            out.push_str(&deep_nesting(rng));
            out.push_str(&lines[k..].concat());
            out
        }
        7 => {
            // insert a hostile token at a character boundary
            let cut = char_boundary(s, rng.below(s.len() + 1));
            format!("{}{}{}", &s[..cut], rng.pick(&HOSTILE_TOKENS), &s[cut..])
        }
        8 => {
            // truncate
            s[..char_boundary(s, rng.below(s.len() + 1))].to_string()
        }
        _ => {
            // swap two lines
            if lines.len() < 2 {
                return s.to_string();
            }
            let (i, j) = (rng.below(lines.len()), rng.below(lines.len()));
            let mut v: Vec<&str> = lines.clone();
            v.swap(i, j);
            v.concat()
        }
    }
}

fn char_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// One to three byte mutations of a binary file: bit flips, byte overwrites, length-field
/// smashing (eight bytes set to a huge little-endian value), truncation.
pub fn mutate_bytes(bytes: &[u8], rng: &mut SplitMix64) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..1 + rng.below(3) {
        if b.is_empty() {
            break;
        }
        let at = rng.below(b.len());
        match rng.below(5) {
            0 | 1 => b[at] ^= 1 << rng.below(8),
            2 => b[at] = rng.next_u64() as u8,
            3 => {
                let huge = *rng.pick(&[u64::MAX, 1 << 40, 1 << 33, u32::MAX as u64 + 7]);
                for (k, byte) in huge.to_le_bytes().iter().enumerate() {
                    if let Some(x) = b.get_mut(at + k) {
                        *x = *byte;
                    }
                }
            }
            _ => b.truncate(at),
        }
    }
    b
}
