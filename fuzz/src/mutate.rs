//! Seeded mutations for the bounded run in `cargo test`: the byte-level moves of
//! coverage-guided fuzzers (bit flips, inserts, deletes, splices, interesting integers
//! written over what may be a length field, numbers in text replaced), from the
//! workspace's `SplitMix64`, so a seed gives the same inputs on every machine.

use harness::rng::SplitMix64;

/// Values that break size arithmetic: zero, -1, the sign and overflow edges.
const INTERESTING: [u64; 9] = [
    0,
    1,
    0x7f,
    0xff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    1 << 63,
    u64::MAX,
];

/// Numbers written over a run of digits in text formats (counts, shapes, sizes).
const NUMBERS: [&str; 8] = [
    "0",
    "-1",
    "4294967296",
    "2147483648",
    "9223372036854775808",
    "1e308",
    "99999999999999999999",
    "NaN",
];

/// A mutator over a seed corpus.
pub struct Mutator<'a> {
    rng: SplitMix64,
    seeds: &'a [Vec<u8>],
}

impl<'a> Mutator<'a> {
    /// Mutations of `seeds` (at least one, possibly empty) from the seed `seed`.
    pub fn new(seeds: &'a [Vec<u8>], seed: u64) -> Mutator<'a> {
        assert!(!seeds.is_empty(), "a mutator needs at least one seed input");
        Mutator {
            rng: SplitMix64::seeded(seed),
            seeds,
        }
    }

    /// The next input: a seed with one to four mutations.
    pub fn next_input(&mut self) -> Vec<u8> {
        let mut data = self.seeds[self.rng.below(self.seeds.len())].clone();
        for _ in 0..1 + self.rng.below(4) {
            self.mutate(&mut data);
        }
        data
    }

    fn mutate(&mut self, data: &mut Vec<u8>) {
        let at = |rng: &mut SplitMix64, len: usize| rng.below(len + 1);
        match self.rng.below(8) {
            0 if !data.is_empty() => {
                let i = self.rng.below(data.len());
                data[i] ^= 1 << self.rng.below(8);
            }
            1 if !data.is_empty() => {
                let i = self.rng.below(data.len());
                data[i] = self.rng.next_u64() as u8;
            }
            2 => {
                let i = at(&mut self.rng, data.len());
                let n = 1 + self.rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| self.rng.next_u64() as u8).collect();
                data.splice(i..i, bytes);
            }
            3 if !data.is_empty() => {
                let i = self.rng.below(data.len());
                let n = 1 + self.rng.below((data.len() - i).min(64));
                data.drain(i..i + n);
            }
            4 => {
                // Splice: this input's head, another seed's tail.
                let other = &self.seeds[self.rng.below(self.seeds.len())];
                let (i, j) = (
                    at(&mut self.rng, data.len()),
                    at(&mut self.rng, other.len()),
                );
                data.truncate(i);
                data.extend_from_slice(&other[j..]);
            }
            5 if !data.is_empty() => {
                let value = INTERESTING[self.rng.below(INTERESTING.len())];
                let width = [1, 2, 4, 8][self.rng.below(4)];
                let bytes = if self.rng.below(2) == 0 {
                    value.to_le_bytes()
                } else {
                    value.to_be_bytes()
                };
                let bytes = &bytes[..width];
                let i = self.rng.below(data.len());
                let end = (i + width).min(data.len());
                data[i..end].copy_from_slice(&bytes[..end - i]);
            }
            6 => {
                let digits: Vec<usize> = (0..data.len())
                    .filter(|&i| data[i].is_ascii_digit())
                    .collect();
                if let Some(&start) = digits.get(self.rng.below(digits.len())) {
                    let end = (start..data.len())
                        .find(|&i| !data[i].is_ascii_digit())
                        .unwrap_or(data.len());
                    let number = NUMBERS[self.rng.below(NUMBERS.len())];
                    data.splice(start..end, number.bytes());
                }
            }
            _ if data.len() > 1 => {
                // Repeat a chunk: lists, nesting and repeated records grow.
                let i = self.rng.below(data.len());
                let n = 1 + self.rng.below((data.len() - i).min(256));
                let chunk = data[i..i + n].to_vec();
                let times = 1 + self.rng.below(8);
                for _ in 0..times {
                    data.splice(i..i, chunk.iter().copied());
                }
            }
            _ => data.push(self.rng.next_u64() as u8),
        }
    }
}
