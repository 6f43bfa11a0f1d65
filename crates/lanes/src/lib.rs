//! Lanes: one kernel, written once, stepping `L` scenarios at a time, with the same
//! f64 in every lane width and on every instruction set.
//!
//! - [`Lane`]: what a kernel computes with. `f64` is the lane of width 1 (what
//!   `pegasus sim step` runs); [`F64s<N>`] holds `N` scenarios, structure of arrays.
//! - [`math`]: `sin`, `cos`, `exp`, `ln`, `tanh` and the rest, written once over
//!   [`Lane`] from IEEE-exact operations only (`+ − × ÷ √`, comparisons, bit
//!   moves). libm is never called, so results do not depend on the machine's libm,
//!   and a lane's value never depends on its width or its neighbours.
//! - [`Isa`] and [`dispatch`]: the widest instruction set this CPU has, chosen at run
//!   time, for a [`LaneKernel`].
//!
//! Why the bits agree: every operation used is correctly rounded by IEEE 754 on every
//! instruction set (SSE2, AVX2 and AVX-512 round `+ − × ÷ √` the same way), and Rust
//! never contracts `a·b + c` into a fused multiply-add. Each lane runs the same
//! operations in the same order as the scalar code, so only the speed changes.

#![deny(missing_docs)]

mod isa;
mod lane;
pub mod math;
mod wide;

pub use isa::{Isa, LaneKernel, dispatch};
pub use lane::{Lane, Mask};
pub use wide::{F64s, M64s};
