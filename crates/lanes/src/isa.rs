//! Instruction sets, detected at run time, and the dispatch of a kernel to the widest.

use std::fmt;

use crate::wide::F64s;

/// A kernel generic over the lane type, run by [`dispatch`] with the lanes of an
/// instruction set. Its `run` must be `#[inline(always)]`: inlined into the
/// dispatcher's function, it is compiled for that function's instruction set.
pub trait LaneKernel {
    /// What the kernel returns.
    type Output;
    /// Runs with lanes `L`.
    fn run<L: crate::Lane>(self) -> Self::Output;
}

/// How a kernel steps its scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// One scenario at a time, in `f64` (no lanes).
    Scalar,
    /// 4 lanes in pairs of 128-bit registers: the x86-64 baseline, and any other
    /// architecture's portable vectors.
    Sse2,
    /// 4 lanes in 256-bit registers.
    Avx2,
    /// 8 lanes in 512-bit registers.
    Avx512,
}

impl Isa {
    /// Every instruction set this build knows, narrowest first.
    pub const ALL: [Isa; 4] = [Isa::Scalar, Isa::Sse2, Isa::Avx2, Isa::Avx512];

    /// The name used in benchmark rows and messages.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Sse2 => "sse2",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Scenarios stepped together.
    pub fn width(self) -> usize {
        match self {
            Isa::Scalar => 1,
            Isa::Sse2 | Isa::Avx2 => 4,
            Isa::Avx512 => 8,
        }
    }

    /// Whether this CPU can run it.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Scalar | Isa::Sse2 => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }

    /// The instruction sets this CPU can run, narrowest first (scalar included).
    pub fn available() -> Vec<Isa> {
        Isa::ALL
            .into_iter()
            .filter(|isa| isa.is_available())
            .collect()
    }

    /// The lanes a kernel uses unless told otherwise: the widest this CPU runs, the
    /// fastest measured (`pegasus bench --kernels`). `PEGASUS_ISA=avx2` (or `sse2`,
    /// `scalar`) chooses another; every choice gives the same bits.
    pub fn preferred() -> Isa {
        static PREFERRED: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *PREFERRED.get_or_init(|| {
            let chosen = std::env::var("PEGASUS_ISA")
                .ok()
                .and_then(|name| Isa::parse(&name))
                .filter(|isa| isa.is_available());
            chosen.unwrap_or_else(|| {
                let widest = Isa::available().into_iter().next_back();
                widest.unwrap_or(Isa::Scalar)
            })
        })
    }

    /// The instruction set called `name` ([`Isa::name`]).
    pub fn parse(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|isa| isa.name() == name)
    }
}

impl fmt::Display for Isa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Runs `kernel` with the lanes of `isa`, compiled for that instruction set.
///
/// # Panics
/// If this CPU cannot run `isa` ([`Isa::is_available`]): running it would be
/// undefined behaviour.
pub fn dispatch<K: LaneKernel>(isa: Isa, kernel: K) -> K::Output {
    assert!(isa.is_available(), "this CPU has no {isa}");
    match isa {
        Isa::Scalar => kernel.run::<f64>(),
        Isa::Sse2 => kernel.run::<F64s<4>>(),
        // SAFETY: the CPU has the instruction set, checked above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { run_avx2(kernel) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { run_avx512(kernel) },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx2 | Isa::Avx512 => unreachable!("not available off x86-64"),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<K: LaneKernel>(kernel: K) -> K::Output {
    kernel.run::<F64s<4>>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<K: LaneKernel>(kernel: K) -> K::Output {
    kernel.run::<F64s<8>>()
}
