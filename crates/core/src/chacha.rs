//! ChaCha8, sixteen blocks at a time: the generator behind every scenario stream.
//!
//! A stream is ChaCha8 (Bernstein's ChaCha with 8 rounds) under a 256-bit key, with
//! a 64-bit block counter in words 12–13 and the 64-bit stream id in words 14–15 of
//! the input block, as `rand_chacha::ChaCha8Rng` lays them out; its numbers are the
//! output words in order, two little-endian `u32`s to a `u64`. The tests hold these
//! numbers to `rand_chacha`'s, stream by stream, at any position.
//!
//! [`Blocks::draw`] computes up to [`LANES`] blocks in one pass, each lane its own
//! stream and counter: the blocks of several scenarios' streams, or several blocks of
//! one. The pass is one loop over the lanes with the rounds written out inside, so
//! the compiler turns it into vector instructions of the width [`dispatch`] chose;
//! integer arithmetic is exact, so every width gives the same words.
//!
//! [`dispatch`]: pegasus_lanes::dispatch

use pegasus_lanes::{Isa, Lane, LaneKernel};

/// Blocks computed in one pass.
pub const LANES: usize = 16;

/// Numbers (`u64`) in one block of 16 words.
pub const NUMBERS_PER_BLOCK: u64 = 8;

/// "expand 32-byte k", the constant first row.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// One stream: a key, a stream id, and the position of its next number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stream {
    key: [u32; 8],
    id: u64,
    /// Index of the next number: number `k` is words `2k` and `2k + 1`.
    next: u64,
}

impl Stream {
    /// The stream `id` under the 32-byte `key`, at its first number.
    pub fn new(key: &[u8; 32], id: u64) -> Stream {
        let mut words = [0u32; 8];
        for (word, bytes) in words.iter_mut().zip(key.chunks_exact(4)) {
            *word = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
        }
        Stream {
            key: words,
            id,
            next: 0,
        }
    }

    /// The same stream positioned at number `k`.
    pub fn at(self, k: u64) -> Stream {
        Stream { next: k, ..self }
    }

    /// The next number.
    pub fn next_u64(&mut self) -> u64 {
        let mut out = [0u64];
        Blocks::new(Isa::Scalar).draw(&mut [(self, &mut out[..])]);
        out[0]
    }
}

/// The pass of [`LANES`] blocks, compiled for the instruction set it runs on.
pub struct Blocks {
    isa: Isa,
}

/// Input words 4–15 of each lane's block (key, counter, stream id), word by word
/// (`[w - 4][lane]`): the vectorizer loads each word of all the lanes at once.
struct Inputs([[u32; LANES]; 12]);

impl Blocks {
    /// Passes run with the lanes of `isa`.
    pub fn new(isa: Isa) -> Blocks {
        Blocks { isa }
    }

    /// Fills each request's slice with its stream's next numbers, in order, and
    /// advances the stream past them. All the blocks the requests need are computed
    /// together, [`LANES`] at a time, whichever stream they belong to.
    pub fn draw(&self, requests: &mut [(&mut Stream, &mut [u64])]) {
        self.draw_as(requests, |x| x);
    }

    /// [`Blocks::draw`], each number stored as `convert` makes it: a draw written
    /// straight where it is kept.
    #[inline]
    pub fn draw_as<T: Copy>(
        &self,
        requests: &mut [(&mut Stream, &mut [T])],
        convert: impl Fn(u64) -> T,
    ) {
        let spans: Vec<(u64, usize)> = requests
            .iter()
            .map(|(stream, out)| (stream.next, out.len()))
            .collect();
        let mut pieces = spans
            .iter()
            .enumerate()
            .flat_map(|(r, &(next, len))| pieces_of(r, next, len));
        let mut written = vec![0usize; requests.len()];
        let mut chunk = [Piece::default(); LANES];
        loop {
            let mut count = 0;
            for (slot, piece) in chunk.iter_mut().zip(pieces.by_ref()) {
                *slot = piece;
                count += 1;
            }
            if count == 0 {
                break;
            }
            let chunk = &chunk[..count];
            let mut inputs = Inputs([[0; LANES]; 12]);
            for (lane, piece) in chunk.iter().enumerate() {
                let stream = &requests[piece.request].0;
                let words = stream.key.iter().copied().chain([
                    piece.counter as u32,
                    (piece.counter >> 32) as u32,
                    stream.id as u32,
                    (stream.id >> 32) as u32,
                ]);
                for (row, word) in inputs.0.iter_mut().zip(words) {
                    row[lane] = word;
                }
            }
            let words = pegasus_lanes::dispatch(self.isa, Pass(&inputs));
            for (lane, piece) in chunk.iter().enumerate() {
                let r = piece.request;
                let out = &mut requests[r].1[written[r]..written[r] + piece.take];
                let number = |k: usize| {
                    convert(
                        u64::from(words[2 * k][lane]) | (u64::from(words[2 * k + 1][lane]) << 32),
                    )
                };
                if let Ok(block) = <&mut [T; 8]>::try_from(&mut *out) {
                    // A whole block, the common case: a fixed-size copy.
                    *block = std::array::from_fn(number);
                } else {
                    for (j, slot) in out.iter_mut().enumerate() {
                        *slot = number(piece.skip + j);
                    }
                }
                written[r] += piece.take;
            }
        }
        for (stream, out) in requests.iter_mut() {
            stream.next += out.len() as u64;
        }
    }
}

/// The part of one block that one request takes.
#[derive(Clone, Copy, Default)]
struct Piece {
    request: usize,
    /// The block's counter.
    counter: u64,
    /// Its first number wanted, and how many.
    skip: usize,
    take: usize,
}

/// The pieces of blocks that `len` numbers from number `next` on span, in order.
fn pieces_of(request: usize, next: u64, len: usize) -> impl Iterator<Item = Piece> {
    let end = next + len as u64;
    let mut k = next;
    std::iter::from_fn(move || {
        (k < end).then(|| {
            let skip = k % NUMBERS_PER_BLOCK;
            let take = (NUMBERS_PER_BLOCK - skip).min(end - k);
            let piece = Piece {
                request,
                counter: k / NUMBERS_PER_BLOCK,
                skip: skip as usize,
                take: take as usize,
            };
            k += take;
            piece
        })
    })
}

/// One pass: word `w` of lane `i`'s block at `[w][i]`.
struct Pass<'a>(&'a Inputs);

impl LaneKernel for Pass<'_> {
    type Output = [[u32; LANES]; 16];

    #[inline(always)]
    fn run<L: Lane>(self) -> [[u32; LANES]; 16] {
        let w = &self.0.0;
        let mut out = [[0u32; LANES]; 16];
        // One loop, over the lanes, for the vectorizer; the rounds are straight-line.
        #[allow(clippy::needless_range_loop)]
        for lane in 0..LANES {
            let input = [
                SIGMA[0],
                SIGMA[1],
                SIGMA[2],
                SIGMA[3],
                w[0][lane],
                w[1][lane],
                w[2][lane],
                w[3][lane],
                w[4][lane],
                w[5][lane],
                w[6][lane],
                w[7][lane],
                w[8][lane],
                w[9][lane],
                w[10][lane],
                w[11][lane],
            ];
            let mut x = input;
            double_round(&mut x);
            double_round(&mut x);
            double_round(&mut x);
            double_round(&mut x);
            // Written out: an inner loop would keep the lane loop from vectorizing.
            macro_rules! finish {
                ($($w:literal)*) => { $( out[$w][lane] = x[$w].wrapping_add(input[$w]); )* };
            }
            finish!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
        }
        out
    }
}

/// A column round, then a diagonal round.
#[inline(always)]
fn double_round(x: &mut [u32; 16]) {
    quarter_round(x, 0, 4, 8, 12);
    quarter_round(x, 1, 5, 9, 13);
    quarter_round(x, 2, 6, 10, 14);
    quarter_round(x, 3, 7, 11, 15);
    quarter_round(x, 0, 5, 10, 15);
    quarter_round(x, 1, 6, 11, 12);
    quarter_round(x, 2, 7, 8, 13);
    quarter_round(x, 3, 4, 9, 14);
}

#[inline(always)]
fn quarter_round(x: &mut [u32; 16], a: usize, b: usize, c: usize, d: usize) {
    x[a] = x[a].wrapping_add(x[b]);
    x[d] = (x[d] ^ x[a]).rotate_left(16);
    x[c] = x[c].wrapping_add(x[d]);
    x[b] = (x[b] ^ x[c]).rotate_left(12);
    x[a] = x[a].wrapping_add(x[b]);
    x[d] = (x[d] ^ x[a]).rotate_left(8);
    x[c] = x[c].wrapping_add(x[d]);
    x[b] = (x[b] ^ x[c]).rotate_left(7);
}

#[cfg(test)]
mod tests {
    use rand_chacha::ChaCha8Rng;
    use rand_core::{Rng, SeedableRng};

    use super::*;

    fn reference(key: [u8; 32], id: u64, k: u64, count: usize) -> Vec<u64> {
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(id);
        rng.set_word_pos(2 * u128::from(k));
        (0..count).map(|_| rng.next_u64()).collect()
    }

    /// The numbers of rand_chacha's ChaCha8Rng, at any position, for any stream, on
    /// every instruction set, drawn alone or many streams together.
    #[test]
    fn the_numbers_are_rand_chachas() {
        let mut key = [0u8; 32];
        for (i, b) in key.iter_mut().enumerate() {
            *b = (i * 37 + 11) as u8;
        }
        let ids = [0, 1, 1 << 62, (1 << 63) | 12345, u64::MAX];
        let starts = [0, 1, 7, 8, 9, 1000, (1 << 40) + 3];
        let counts = [1, 7, 8, 9, 33, 200];
        for isa in Isa::available() {
            let blocks = Blocks::new(isa);
            let mut streams = Vec::new();
            let mut expected = Vec::new();
            for (i, &id) in ids.iter().enumerate() {
                for (j, &start) in starts.iter().enumerate() {
                    let count = counts[(i + j) % counts.len()];
                    streams.push((Stream::new(&key, id).at(start), vec![0; count]));
                    expected.push(reference(key, id, start, count));
                }
            }
            let mut requests: Vec<(&mut Stream, &mut [u64])> = streams
                .iter_mut()
                .map(|(s, out)| (s, out.as_mut_slice()))
                .collect();
            blocks.draw(&mut requests);
            for ((stream, out), (want, start)) in streams
                .iter()
                .zip(expected.iter().zip(starts.iter().cycle()))
            {
                assert_eq!(out, want, "{isa}: stream {} from {start}", stream.id);
                assert_eq!(stream.next, start + out.len() as u64);
            }
        }
        let mut one = Stream::new(&key, 5);
        let sequential: Vec<u64> = (0..20).map(|_| one.next_u64()).collect();
        assert_eq!(sequential, reference(key, 5, 0, 20));
    }
}
