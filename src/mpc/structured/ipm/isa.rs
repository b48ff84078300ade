//! The instruction set the iteration runs in, chosen at run time.
//!
//! The passes are loops over the `LANES` cones of a tile, which the compiler vectorises; how
//! wide depends on the target features it may use. The library is one binary for any x86-64
//! host (the FMUs carry one `.so`), so the whole iteration is compiled three times, with the
//! baseline target, with AVX2 and FMA, and with AVX-512 F/VL/DQ (a tile row of `LANES = 8`
//! cones is then one register), and [`Isa::detect`] picks the widest the CPU has, once per
//! solve. The entry points are `Solve::run_avx2`, `Solve::run_avx512` (the calling thread)
//! and [`Isa::run_shard`] (the helper thread, in the same instruction set); everything the
//! iteration reaches that is `#[inline(always)]` is compiled inside them (see the module docs
//! of `ipm`, "Inlining across the files").

use super::shard::{HVecs, Job, Partial, Shard};
use super::{IpmOutput, Solve};

/// The instruction set the passes were compiled for, chosen once per solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Isa {
    Generic,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    pub(super) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f")
                && has!("avx512vl")
                && has!("avx512dq")
                && has!("avx2")
                && has!("fma")
            {
                return Isa::Avx512;
            }
            if has!("avx2") && has!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Generic
    }

    /// One job on one shard, in this instruction set (the helper thread's entry).
    pub(super) fn run_shard(self, shard: &mut Shard, hv: &HVecs, job: Job) -> Partial {
        match self {
            Isa::Generic => shard.run(hv, job),
            // SAFETY: `detect` chose these only if the CPU supports their features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { shard_avx2(shard, hv, job) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { shard_avx512(shard, hv, job) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn shard_avx2(shard: &mut Shard, hv: &HVecs, job: Job) -> Partial {
    shard.run(hv, job)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
unsafe fn shard_avx512(shard: &mut Shard, hv: &HVecs, job: Job) -> Partial {
    shard.run(hv, job)
}

impl Solve<'_> {
    /// Dispatches to the iteration compiled for the chosen instruction set.
    pub(super) fn run(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        match self.isa {
            Isa::Generic => self.run_generic(warm),
            // SAFETY: `Isa::detect` chose these only if the CPU supports their features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { self.run_avx2(warm) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { self.run_avx512(warm) },
        }
    }

    /// [`Self::run_generic`] compiled with AVX2 and FMA enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        self.run_generic(warm)
    }

    /// [`Self::run_generic`] compiled with AVX-512 (F, VL, DQ), AVX2 and FMA enabled: a tile
    /// row of `LANES = 8` cones is one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
    unsafe fn run_avx512(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        self.run_generic(warm)
    }
}
