//! The mutation engine: a valid seed in, a hostile variant out, deterministic in its RNG.
//!
//! Bytes ([`mutate_bytes`]) get one to four stacked edits: bit flips, random bytes, length-
//! field edits (a 2-, 4- or 8-byte word at a random offset, either byte order, set to a
//! boundary value or nudged by a small delta), truncations, deletions, duplications and
//! splices from another seed. JSON ([`mutate_json`]) gets value edits at a random node
//! (type swaps, boundary numbers, long strings, deep nesting, removed or repeated members),
//! and sometimes a byte edit of the re-serialised text.

use rand::{Rng, RngCore};
use serde_json::Value;

/// Longest input a mutation produces, bytes: 4 MiB plus the largest seed.
const GROW_LIMIT: usize = 4 << 20;

/// Boundary values written into length fields.
const BOUNDARIES: [u64; 14] = [
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0xffff_ffff,
    1 << 32,
    1 << 40,
    i64::MAX as u64,
    u64::MAX,
];

/// A variant of `seed`; `others` are the target's other seeds, spliced from.
pub fn mutate_bytes(rng: &mut impl RngCore, seed: &[u8], others: &[Vec<u8>]) -> Vec<u8> {
    let mut out = seed.to_vec();
    let edits = rng.random_range(1..=4);
    for _ in 0..edits {
        edit_bytes(rng, &mut out, others);
    }
    out
}

fn edit_bytes(rng: &mut impl RngCore, out: &mut Vec<u8>, others: &[Vec<u8>]) {
    if out.is_empty() {
        out.push(rng.random());
        return;
    }
    let len = out.len();
    // Structure sits near the ends of most formats (headers, footers, summaries): half the
    // offsets fall in the first or last 256 bytes.
    let at = |rng: &mut dyn RngCore| -> usize {
        match rng.random_range(0..4) {
            0 => rng.random_range(0..len.min(256)),
            1 => len - 1 - rng.random_range(0..len.min(256)),
            _ => rng.random_range(0..len),
        }
    };
    match rng.random_range(0..9) {
        0 => {
            let i = at(rng);
            out[i] ^= 1 << rng.random_range(0..8);
        }
        1 => {
            let i = at(rng);
            out[i] = rng.random();
        }
        2 | 3 => {
            // A length field: a word at a random offset set to a boundary or nudged.
            let width = [2usize, 4, 8][rng.random_range(0..3)];
            if len < width {
                return;
            }
            let i = at(rng).min(len - width);
            let big_endian = rng.random_bool(0.3);
            let word = &mut out[i..i + width];
            let mut buf = [0u8; 8];
            if big_endian {
                buf[8 - width..].copy_from_slice(word);
            } else {
                buf[..width].copy_from_slice(word);
            }
            let old = if big_endian {
                u64::from_be_bytes(buf)
            } else {
                u64::from_le_bytes(buf)
            };
            let new = if rng.random_bool(0.5) {
                BOUNDARIES[rng.random_range(0..BOUNDARIES.len())]
            } else {
                let delta = rng.random_range(1..=16u64);
                if rng.random_bool(0.5) {
                    old.wrapping_add(delta)
                } else {
                    old.wrapping_sub(delta)
                }
            };
            let bytes = if big_endian {
                new.to_be_bytes()
            } else {
                new.to_le_bytes()
            };
            if big_endian {
                word.copy_from_slice(&bytes[8 - width..]);
            } else {
                word.copy_from_slice(&bytes[..width]);
            }
        }
        4 => out.truncate(rng.random_range(0..len)),
        5 => {
            let start = at(rng);
            let end = (start + rng.random_range(1..=len.min(4096))).min(len);
            out.drain(start..end);
        }
        6 => {
            if len >= GROW_LIMIT {
                return;
            }
            let start = at(rng);
            let end = (start + rng.random_range(1..=len.min(4096))).min(len);
            let copy = out[start..end].to_vec();
            let to = rng.random_range(0..=len);
            out.splice(to..to, copy);
        }
        _ => {
            // A splice: a piece of another seed over or into this one.
            let Some(other) = (!others.is_empty())
                .then(|| &others[rng.random_range(0..others.len())])
                .filter(|o| !o.is_empty())
            else {
                return;
            };
            let start = rng.random_range(0..other.len());
            let end = (start + rng.random_range(1..=other.len().min(4096))).min(other.len());
            let piece = &other[start..end];
            let to = rng.random_range(0..=len);
            if rng.random_bool(0.5) || len >= GROW_LIMIT {
                let end = (to + piece.len()).min(len);
                out.splice(to..end, piece.iter().copied());
            } else {
                out.splice(to..to, piece.iter().copied());
            }
        }
    }
}

/// A variant of the JSON `seed`: one to three value edits, then in one case of eight a byte
/// edit of the serialised text.
pub fn mutate_json(rng: &mut impl RngCore, seed: &Value) -> Vec<u8> {
    let mut value = seed.clone();
    for _ in 0..rng.random_range(1..=3) {
        let nodes = count_nodes(&value);
        let target = rng.random_range(0..nodes);
        let mut index = 0;
        edit_node(rng, &mut value, target, &mut index);
    }
    let mut bytes = serde_json::to_vec(&value).unwrap_or_default();
    if rng.random_ratio(1, 8) {
        edit_bytes(rng, &mut bytes, &[]);
    }
    bytes
}

fn count_nodes(value: &Value) -> usize {
    1 + match value {
        Value::Array(items) => items.iter().map(count_nodes).sum(),
        Value::Object(members) => members.values().map(count_nodes).sum(),
        _ => 0,
    }
}

/// Edits node number `target` (pre-order) of `value`; `index` counts the nodes passed.
fn edit_node(rng: &mut impl RngCore, value: &mut Value, target: usize, index: &mut usize) -> bool {
    if *index == target {
        edit_value(rng, value);
        return true;
    }
    *index += 1;
    match value {
        Value::Array(items) => items
            .iter_mut()
            .any(|item| edit_node(rng, item, target, index)),
        Value::Object(members) => members
            .values_mut()
            .any(|member| edit_node(rng, member, target, index)),
        _ => false,
    }
}

fn edit_value(rng: &mut impl RngCore, value: &mut Value) {
    let numbers = [
        Value::from(0),
        Value::from(-1),
        Value::from(u64::MAX),
        Value::from(i64::MIN),
        Value::from(1e308),
        Value::from(-1e308),
        Value::from(5e-324),
        Value::from(4_294_967_296u64),
        Value::from(0.5),
    ];
    match rng.random_range(0..10) {
        0 => *value = Value::Null,
        1 => *value = Value::Bool(rng.random()),
        2 => *value = numbers[rng.random_range(0..numbers.len())].clone(),
        3 => {
            // Past `schemas::limits::MAX_COMPLAINT_BYTES` (16 KiB) at the longest.
            let n = [0usize, 1, 256, 17_000][rng.random_range(0..4)];
            *value = Value::String("\u{e9}a\"\\\u{0}".chars().cycle().take(n).collect());
        }
        4 => {
            // Deep nesting, past serde_json's recursion limit (128) at the deepest.
            let depth = [8usize, 130, 300][rng.random_range(0..3)];
            let mut v = Value::Null;
            for _ in 0..depth {
                v = Value::Array(vec![v]);
            }
            *value = v;
        }
        5 => *value = Value::Array(Vec::new()),
        6 => *value = Value::Object(serde_json::Map::new()),
        7 => match value {
            Value::Object(members) if !members.is_empty() => {
                let i = rng.random_range(0..members.len());
                if let Some(key) = members.keys().nth(i).cloned() {
                    members.remove(&key);
                }
            }
            Value::Array(items) if !items.is_empty() => {
                let i = rng.random_range(0..items.len());
                items.remove(i);
            }
            _ => *value = Value::String(String::new()),
        },
        8 => match value {
            Value::Array(items) if !items.is_empty() => {
                let i = rng.random_range(0..items.len());
                let copy = items[i].clone();
                let times = [1usize, 10, 200][rng.random_range(0..3)];
                for _ in 0..times {
                    items.push(copy.clone());
                }
            }
            Value::Object(members) => {
                members.insert("unknown_field".into(), Value::from(1));
            }
            Value::Number(n) => {
                let f = n.as_f64().unwrap_or(0.0);
                *value = Value::from(-f);
            }
            Value::String(s) => s.push('\u{fffd}'),
            _ => {}
        },
        _ => {
            // A number nudged or a string as a number.
            *value = match value {
                Value::Number(n) => Value::from(n.as_f64().unwrap_or(0.0) * 1e6),
                Value::String(_) => Value::from(1),
                _ => Value::String("1".into()),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn mutations_are_deterministic_and_change_the_seed() {
        let seed: Vec<u8> = (0..=255).collect();
        let run = |s| {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            (0..100)
                .map(|_| mutate_bytes(&mut rng, &seed, &[]))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        let changed = run(7).iter().filter(|m| **m != seed).count();
        // A few edits leave the input as it was (a byte set to its own value, a splice with no
        // other seed): measured 90 of 100 changed at seed 7.
        assert!(changed >= 85, "{changed} of 100 changed");
    }

    #[test]
    fn json_mutations_edit_values() {
        let seed = serde_json::json!({"a": [1, 2, {"b": "x"}], "c": 1.5});
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let text = serde_json::to_vec(&seed).unwrap_or_default();
        let changed = (0..100)
            .filter(|_| mutate_json(&mut rng, &seed) != text)
            .count();
        assert!(changed > 80, "{changed} of 100 changed");
    }
}
