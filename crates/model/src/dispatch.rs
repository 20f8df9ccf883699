//! Run-time choice of the instruction set the hot kernels run on.
//!
//! The workspace builds for the x86-64 baseline (SSE2), so the binary runs on any x86-64 CPU.
//! A [`Kernel`] is compiled twice, into [`run_on`]'s two variants: the baseline one, and one with
//! `#[target_feature(enable = "avx2,fma")]` (the x86-64-v3 vector width, 4 doubles); [`run`]
//! takes the AVX2 variant when the CPU has AVX2 and FMA (`is_x86_feature_detected!`, cached by
//! std) and the baseline otherwise. A kernel's `run` must be `#[inline(always)]`, and so must
//! every hot function it calls, so that their loops are compiled inside each variant.
//!
//! Results are bit-identical on both paths: the kernels use only `+ - * /`, `sqrt`, selects and
//! sign operations, which IEEE 754 rounds the same at any vector width, and Rust neither
//! reassociates nor contracts floating-point operations (no FMA is formed from `a * b + c`, and
//! the kernels never call `mul_add`); `powf` is the same library call on both paths. The test
//! `kernel_paths_are_bit_identical` (crates/model/tests/dispatch.rs) checks it.
//!
//! This is the only module of the workspace with `unsafe` code (the workspace denies it, this
//! module allows it): calling a `#[target_feature]` function from code compiled without those
//! features is `unsafe`, and is sound only after the run-time check.
#![allow(unsafe_code)]

/// An instruction set a kernel can run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// The x86-64 baseline (SSE2, 2 doubles per vector), or the target's default elsewhere.
    Baseline,
    /// x86-64 with AVX2 and FMA (4 doubles per vector).
    Avx2Fma,
}

impl Isa {
    /// The best instruction set this CPU supports.
    pub fn detected() -> Self {
        if Isa::Avx2Fma.is_available() {
            Isa::Avx2Fma
        } else {
            Isa::Baseline
        }
    }

    /// True when this CPU can run kernels compiled for `self`.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Baseline => true,
            Isa::Avx2Fma => avx2_fma_detected(),
        }
    }

    /// `baseline` or `avx2-fma`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2Fma => "avx2-fma",
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn avx2_fma_detected() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
fn avx2_fma_detected() -> bool {
    false
}

/// A computation compiled once per instruction set: `run` must be `#[inline(always)]`, and so
/// must the hot functions it calls.
pub trait Kernel {
    /// What the kernel returns.
    type Output;
    /// The computation.
    fn run(self) -> Self::Output;
}

/// Runs `kernel` on the best instruction set of this CPU ([`Isa::detected`]).
pub fn run<K: Kernel>(kernel: K) -> K::Output {
    run_on(Isa::detected(), kernel)
}

/// Runs `kernel` compiled for `isa`; an `isa` this CPU lacks ([`Isa::is_available`] false)
/// runs the baseline variant.
#[inline]
pub fn run_on<K: Kernel>(isa: Isa, kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2Fma && avx2_fma_detected() {
        // SAFETY: `avx2_fma` is compiled with `target_feature(enable = "avx2,fma")`; the line
        // above checked with `is_x86_feature_detected!` that this CPU has both features, which
        // is the one requirement for calling it.
        return unsafe { avx2_fma(kernel) };
    }
    let _ = isa;
    baseline(kernel)
}

#[inline(never)]
fn baseline<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn avx2_fma<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}
