//! Problems, workspaces and per-cone accessors shared by the tests of the other files: a
//! small random problem ([`tiny_problem`]), a workspace at a random interior point
//! ([`interior_workspace`]), and the cone vectors of a shard as one `(x₀, x₁)` vector each, to
//! compare the tiled passes with the one-cone kernels of `soc`.

use nalgebra::DMatrix;

use super::lanes::{tail_base, LANES};
use super::shard::{DirCones, HVecs, Shard};
use super::{g_apply, Ipm, ScaledProblem, Workspace};
use crate::mpc::structured::{soc, StructuredSettings};

pub(super) fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// `n_g` scenario cones and one demand cone (n_g = 4: remainder tiles only; 11: one full
/// tile, then the demand cone at lane 3 of the second; 16: two full tiles).
pub(super) fn tiny_problem(with_p: bool, n_g: usize) -> ScaledProblem {
    let h = 3;
    let mut sd = 5u64;
    let nc = n_g + 1;
    let d: Vec<f64> = (0..nc * h).map(|_| lcg(&mut sd)).collect();
    let p = with_p.then(|| {
        let b = DMatrix::from_fn(h, h, |_, _| lcg(&mut sd));
        &b * b.transpose()
    });
    ScaledProblem {
        h,
        g: 0.36,
        lo: vec![-1.0; h],
        hi: vec![2.0; h],
        p,
        q: (0..h).map(|_| lcg(&mut sd)).collect(),
        n_g,
        n_i: 1,
        d,
        sigma: (0..nc)
            .map(|c| if c % 2 == 0 { 1.0 } else { -1.0 })
            .collect(),
        weight: (0..nc).map(|c| if c < n_g { 1.0 } else { 3.0 }).collect(),
        level: None,
    }
}

/// Cone `c` of a (head, tail) pair as one vector `(x₀, x₁)`.
pub(super) fn get(x0: &[f64], x1: &[f64], nc: usize, c: usize) -> Vec<f64> {
    let h = x1.len() / nc.div_ceil(LANES) / LANES;
    let mut out = vec![x0[c]];
    out.extend((0..h).map(|i| x1[tail_base(c, h) + i * LANES]));
    out
}

/// Writes cone `c` of a (head, tail) pair from one vector `(x₀, x₁)`.
pub(super) fn put(x0: &mut [f64], x1: &mut [f64], nc: usize, c: usize, x: &[f64]) {
    let h = x1.len() / nc.div_ceil(LANES) / LANES;
    x0[c] = x[0];
    for i in 0..h {
        x1[tail_base(c, h) + i * LANES] = x[1 + i];
    }
}

/// Cone `c`'s slack `(s₀, s₁)` as stored.
pub(super) fn slack(sh: &Shard, c: usize) -> Vec<f64> {
    get(&sh.s0, &sh.s1, sh.nc, c)
}

/// Cone `c`'s slack direction `(ds₀, σ_c M_c du)` of a direction.
pub(super) fn slack_step(sh: &Shard, dir: &DirCones, du: &[f64], m: &[f64], c: usize) -> Vec<f64> {
    let m = if c < sh.n_g { m } else { du };
    let mut ds = vec![dir.ds0[c]];
    ds.extend(m.iter().map(|x| sh.sigma[c] * x));
    ds
}

/// Cone `c`'s NT point `v = (v₀, vcs·s₁ − vcz·z₁)` as [`Shard::top`] leaves it.
pub(super) fn scaling_point(sh: &Shard, c: usize) -> Vec<f64> {
    let h = sh.h;
    let mut v = vec![sh.v0[c]];
    v.extend((0..h).map(|i| {
        let o = tail_base(c, h) + i * LANES;
        sh.vcs[c] * sh.s1[o] - sh.vcz[c] * sh.z1[o]
    }));
    v
}

/// Cone `c`'s affine `dz = (dz₀, (−σ M du − s₁)/β² + kdz·v₁)` (`bz₁ = s₁`).
pub(super) fn affine_dz(sh: &Shard, hv: &HVecs, c: usize) -> Vec<f64> {
    let h = sh.h;
    let m = if c < sh.n_g { &hv.aff_m } else { &hv.aff_du };
    let (v, s) = (scaling_point(sh, c), slack(sh, c));
    let ib2 = 1.0 / (sh.beta[c] * sh.beta[c]);
    let mut dz = vec![sh.aff.dz0[c]];
    dz.extend((0..h).map(|i| ib2 * (-sh.sigma[c] * m[i] - s[1 + i]) + sh.aff.kdz[c] * v[1 + i]));
    dz
}

/// A workspace for the problem with all cones in one shard, at a random strictly interior
/// point (cones and box), after a top pass.
pub(super) fn interior_workspace(pb: &ScaledProblem, seed: u64) -> Workspace {
    let st = StructuredSettings {
        threads: 1,
        ..StructuredSettings::default()
    };
    let mut w = Workspace::default();
    let _ = Ipm::new(pb, &st, &mut w);
    let (h, nc) = (pb.h, pb.n_cones());
    let mut sd = seed;
    let g = &mut w.g;
    // A random u; the slack tails are then d + σ M u, the heads above their norm.
    for i in 0..h {
        g.hv.u[i] = lcg(&mut sd);
    }
    g_apply(pb.g, &g.hv.u.clone(), &mut g.hv.gu);
    let sh = &mut w.shards[0];
    sh.slack_tails(&g.hv);
    for c in 0..nc {
        let s = slack(sh, c);
        sh.s0[c] = soc::dot(&s[1..], &s[1..]).sqrt() + 0.3 + lcg(&mut sd).abs();
        sh.t[c] = sh.s0[c];
        let mut z: Vec<f64> = (0..=h).map(|_| lcg(&mut sd)).collect();
        z[0] = soc::dot(&z[1..], &z[1..]).sqrt() + 0.2 + lcg(&mut sd).abs();
        put(&mut sh.z0, &mut sh.z1, nc, c, &z);
    }
    for i in 0..2 * h {
        g.s_box[i] = 0.5 + lcg(&mut sd).abs();
        g.z_box[i] = 0.5 + lcg(&mut sd).abs();
    }
    w
}
