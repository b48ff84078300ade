//! The fused passes over a shard's tiles, the per-cone work of an iteration.
//!
//! - [`Shard::top`]: the step of the previous iteration, the residuals, the NT scaling, the
//!   predictor's right-hand side and the Schur complement's `V Vᵀ`;
//! - [`Shard::direction`]: back substitution of a solved `du` and the step length (once for the
//!   predictor, once for the corrector);
//! - [`Shard::corrector`]: the corrector's right-hand side;
//! - [`Shard::rhs`]: a right-hand side on its own (the initial point, refinement steps).
//!
//! Each pass reads a tile's stored tails (`s₁, z₁`, and `bz₁` or `dz₁`) in a few row loops run
//! back to back while the tile is in L1, and rebuilds the other cone vectors row by row from
//! per-cone scalars (see `Shard` for what is stored and what is rebuilt). The loops over a
//! tile's rows carry `row_loop_barrier` (see `lanes`); the per-cone scalar formulas are in
//! `kernels`. All four are `#[inline(always)]`, as `Shard::run` is, so that they are compiled
//! inside each instruction set's entry point (see `isa`).

use super::kernels::{nt_coeffs, rhs_coeffs, store_rhs, v_row, CorrectorTile, RhsTile};
use super::lanes::{
    add_lanes, fold_lanes, get_lanes, parts, row_loop_barrier, rows, rows_mut, set_lanes, tile,
    tiles, vvt_batch, LANES, VVT_BATCH,
};
use super::shard::{DirCones, HVecs, Partial, Shard, System};
use crate::mpc::structured::soc;

impl Shard {
    /// Right-hand side of a Newton system, standalone (the initial point, refinement steps and
    /// the tests; the predictor's and corrector's are fused into [`Self::top`] and
    /// [`Self::corrector`]): `p_c = v₁ᵀbz₁`, [`rhs_coeffs`], and the row sums `Σ_c σ ρ̄_c`.
    /// With `refine`, the right-hand side is the dual row error `rt_ref` (and `ru_ref`, used
    /// by the caller) with `bz = 0`; otherwise `(rx_t, bz0, bz1)`.
    #[inline(always)]
    pub(super) fn rhs(&mut self, refine: bool) -> Partial {
        let (h, nc) = (self.h, self.nc);
        let zb = if refine { 0.0 } else { 1.0 };
        let mut out = Partial::new(h);
        let (s1_t, z1_t, bz1_t): (&[f64], &[f64], &[f64]) = (&self.s1, &self.z1, &self.bz1);
        let bx_t: &[f64] = if refine { &self.rt_ref } else { &self.rx_t };
        for (part, _, is_g) in parts(self.n_g, nc, &[], &[]) {
            tiles!(part, |c0, L| {
                let (vcs, vcz) = (tile::<L>(&self.vcs, c0), tile::<L>(&self.vcz, c0));
                let (sr, zr, br) = (
                    &rows(s1_t, c0, h)[..h],
                    &rows(z1_t, c0, h)[..h],
                    &rows(bz1_t, c0, h)[..h],
                );
                let mut p = [0.0f64; L];
                if !refine {
                    for i in 0..h {
                        row_loop_barrier();
                        let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                        let (v, b) = (v_row(&s, &z, &vcs, &vcz), get_lanes::<L>(&br[i], c0));
                        for l in 0..L {
                            p[l] += v[l] * b[l];
                        }
                    }
                }
                let (v0t, at, betat, sg) = (
                    tile::<L>(&self.v0, c0),
                    tile::<L>(&self.a, c0),
                    tile::<L>(&self.beta, c0),
                    tile::<L>(&self.sigma, c0),
                );
                let (bxt, bz0t) = (tile::<L>(bx_t, c0), tile::<L>(&self.bz0, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    rc.set(
                        l,
                        rhs_coeffs(v0t[l], at[l], betat[l], sg[l], bxt[l], bz0t[l], p[l], zb),
                    );
                }
                store_rhs!(self, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                let lanes = &mut self.lanes[..h];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let (v, b) = (v_row(&s, &z, &vcs, &vcz), get_lanes::<L>(&br[i], c0));
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = kv[l] * v[l] + kb[l] * b[l];
                    }
                    add_lanes(&mut lanes[i], x);
                }
            });
            fold_lanes(
                &mut self.lanes,
                if is_g { &mut out.acc_g } else { &mut out.acc_i },
            );
        }
        out
    }

    /// Back substitution of a solved `du` and the step length along the direction, in one pass
    /// over the tails. Per tile: `vm = v₁ᵀM du_δ` (`du_δ` = `dud`, the whole `du` or a
    /// refinement's correction), then the scalars `dt = τ − σ η_h vm/h₀`,
    /// `dz₀` and `kdz` (added to the direction's with `refine`, so that the direction is that
    /// of the refined `du`), `ds₀ = dt − r₀`; then the rows `dz₁ = (−σ M du − bz₁)/β² + kdz·v₁`
    /// (written to `dz1` for the corrector), their row sums `Σ σ dz₁` (the dual row check),
    /// and the step-length dots `s₁ᵀds₁, ‖ds₁‖², z₁ᵀdz₁, ‖dz₁‖²` (for the predictor also
    /// `v₁ᵀds₁, v₁ᵀdz₁`). Returns the largest step keeping the cones' `s, z` inside
    /// ([`soc::max_step_scalars_branchless`] per cone) and the heads' dual row error
    /// `rt_ref = rx_t + dz₀`.
    #[inline(always)]
    pub(super) fn direction(&mut self, hv: &HVecs, sys: System, refine: bool) -> Partial {
        let (h, nc) = (self.h, self.nc);
        let pred = sys == System::Predictor;
        let zb = if refine { 0.0 } else { 1.0 };
        let mut out = Partial::new(h);
        let (s1_t, z1_t): (&[f64], &[f64]) = (&self.s1, &self.z1);
        let bz1_t: &[f64] = if pred { &self.s1 } else { &self.bz1 };
        let dz1_t: &mut [f64] = &mut self.dz1;
        let DirCones { dt, dz0, ds0, kdz } = match sys {
            System::Predictor => &mut self.aff,
            System::Corrector => &mut self.cor,
        };
        let (du, m) = hv.dir(sys);
        let mut alpha = f64::INFINITY;
        for (part, (m_tot, m_del), is_g) in [
            (0..self.n_g, (m, &hv.md[..]), true),
            (self.n_g..nc, (du, &hv.dud[..]), false),
        ] {
            let (m_tot, m_del) = (&m_tot[..h], &m_del[..h]);
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                let (vcs, vcz) = (tile::<L>(&self.vcs, c0), tile::<L>(&self.vcz, c0));
                let (sr, zr, br) = (
                    &rows(s1_t, c0, h)[..h],
                    &rows(z1_t, c0, h)[..h],
                    &rows(bz1_t, c0, h)[..h],
                );
                // (1) vm = v₁ᵀ M du_δ.
                let mut vm = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let v = v_row(&s, &z, &vcs, &vcz);
                    for l in 0..L {
                        vm[l] += v[l] * m_del[i];
                    }
                }
                // dt, dz₀ and kdz: dz = W⁻² y with y = (−dt − bz₀, −σ M du − bz₁), whose
                // v₁ᵀy₁ = −σ vm − p is known. With `refine`, the correction is added to the
                // direction's scalars.
                let mut ib2 = [0.0f64; L];
                let (tau, eta_h, h0t) = (
                    tile::<L>(&self.tau, c0),
                    tile::<L>(&self.eta_h, c0),
                    tile::<L>(&self.h0, c0),
                );
                let (bz0t, pt, v0t, at, betat, r0t) = (
                    tile::<L>(&self.bz0, c0),
                    tile::<L>(&self.p, c0),
                    tile::<L>(&self.v0, c0),
                    tile::<L>(&self.a, c0),
                    tile::<L>(&self.beta, c0),
                    tile::<L>(&self.r0, c0),
                );
                let (mut dtt, mut dz0t, mut kd) =
                    (tile::<L>(dt, c0), tile::<L>(dz0, c0), tile::<L>(kdz, c0));
                let (rxt, mut rtr) = (tile::<L>(&self.rx_t, c0), [0.0f64; L]);
                let mut ds0t = [0.0f64; L];
                for l in 0..L {
                    let dt_c = tau[l] - sg[l] * eta_h[l] * vm[l] / h0t[l];
                    let y0 = -dt_c - zb * bz0t[l];
                    let py = -sg[l] * vm[l] - zb * pt[l];
                    let (r0, c1) = soc::hinv_coeffs(v0t[l], at[l], y0, py);
                    ib2[l] = 1.0 / (betat[l] * betat[l]);
                    let (dz0_c, kd_c) = (ib2[l] * r0, ib2[l] * c1);
                    (dtt[l], dz0t[l], kd[l]) = if refine {
                        (dtt[l] + dt_c, dz0t[l] + dz0_c, kd[l] + kd_c)
                    } else {
                        (dt_c, dz0_c, kd_c)
                    };
                    ds0t[l] = dtt[l] - r0t[l];
                    rtr[l] = rxt[l] + dz0t[l];
                }
                dt[c0..c0 + L].copy_from_slice(&dtt);
                dz0[c0..c0 + L].copy_from_slice(&dz0t);
                kdz[c0..c0 + L].copy_from_slice(&kd);
                ds0[c0..c0 + L].copy_from_slice(&ds0t);
                self.rt_ref[c0..c0 + L].copy_from_slice(&rtr);
                for x in rtr {
                    out.err = out.err.max(x.abs());
                }
                // (2) dz₁ rows, Σ σ dz₁ and the dots.
                let (mut sds, mut dsds, mut zdz, mut dzdz) =
                    ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let (mut vds, mut vdz) = ([0.0f64; L], [0.0f64; L]);
                let lanes = &mut self.lanes[..h];
                let dzr = &mut rows_mut(dz1_t, c0, h)[..h];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let (v, b) = (v_row(&s, &z, &vcs, &vcz), get_lanes::<L>(&br[i], c0));
                    let (mut dz, mut sdz) = ([0.0f64; L], [0.0f64; L]);
                    for l in 0..L {
                        let ds = sg[l] * m_tot[i];
                        dz[l] = ib2[l] * (-sg[l] * m_tot[i] - b[l]) + kd[l] * v[l];
                        sdz[l] = sg[l] * dz[l];
                        sds[l] += s[l] * ds;
                        dsds[l] += ds * ds;
                        zdz[l] += z[l] * dz[l];
                        dzdz[l] += dz[l] * dz[l];
                        vds[l] += v[l] * ds;
                        vdz[l] += v[l] * dz[l];
                    }
                    if !pred {
                        set_lanes(&mut dzr[i], c0, dz);
                    }
                    add_lanes(&mut lanes[i], sdz);
                }
                if pred {
                    self.vds[c0..c0 + L].copy_from_slice(&vds);
                    self.vdz[c0..c0 + L].copy_from_slice(&vdz);
                }
                let (s0, ss, z0, zz) = (
                    tile::<L>(&self.s0, c0),
                    tile::<L>(&self.ss, c0),
                    tile::<L>(&self.z0, c0),
                    tile::<L>(&self.zz, c0),
                );
                let mut a = [0.0f64; L];
                for l in 0..L {
                    let a_s =
                        soc::max_step_scalars_branchless(s0[l], ss[l], sds[l], ds0t[l], dsds[l]);
                    let a_z =
                        soc::max_step_scalars_branchless(z0[l], zz[l], zdz[l], dz0t[l], dzdz[l]);
                    a[l] = a_s.min(a_z);
                }
                for x in a {
                    alpha = alpha.min(x);
                }
            });
            fold_lanes(
                &mut self.lanes,
                if is_g { &mut out.acc_g } else { &mut out.acc_i },
            );
        }
        out.alpha = alpha;
        out
    }

    /// Top of an iteration, one pass over the tails. Per tile:
    /// (0) the step of the previous iteration, `s += α ds`, `z += α dz` (heads and tails; if
    /// `step`), the residuals of the heads, `‖s₁‖², ‖z₁‖², s₁ᵀz₁` and the row sums `Σ σ z₁` of
    /// the dual residual; the NT scaling ([`nt_coeffs`]);
    /// (1) `v₁` with `‖v₁‖², v₁ᵀz₁` and the predictor's `p = v₁ᵀs₁`; then `λ₀`, and the
    /// predictor's [`rhs_coeffs`] (its right-hand side is `bx = −r_x`, `bz = s − r_z`, with
    /// `bz₁ = s₁` as `r₁` is taken as 0);
    /// (2) `λ₁` with `‖λ₁‖²`, and the predictor's row sums `Σ σ ρ̄`;
    /// (3) the Schur complement's `V Vᵀ` (columns `√κ/β · v₁`), lane by lane.
    #[inline(always)]
    pub(super) fn top(&mut self, hv: &HVecs, alpha: f64, step: bool) -> Partial {
        let (h, nc, n_g) = (self.h, self.nc, self.n_g);
        let mut out = Partial::new(h);
        out.acc2_g = vec![0.0; h];
        out.acc2_i = vec![0.0; h];
        // Heads: step, residuals, the predictor's right-hand side.
        for c in 0..nc {
            if step {
                self.t[c] += alpha * self.cor.dt[c];
                self.s0[c] += alpha * self.cor.ds0[c];
                self.z0[c] += alpha * self.cor.dz0[c];
            }
            self.r0[c] = self.s0[c] - self.t[c];
            out.pinf = out.pinf.max(self.r0[c].abs());
            self.r_t[c] = self.weight[c] - self.z0[c];
            out.dinf = out.dinf.max(self.r_t[c].abs());
            out.cnorm = out.cnorm.max(self.weight[c].abs());
            out.pcost += self.weight[c] * self.t[c];
            out.gap += self.s0[c] * self.z0[c];
            self.rx_t[c] = -self.r_t[c];
            self.bz0[c] = self.s0[c] - self.r0[c];
        }
        let mut ok = true;
        let mut gap_l = [0.0f64; LANES];
        let mut diag_l = [0.0f64; LANES];
        self.schur.fill([0.0; LANES]);
        let (s1_t, z1_t, dz1_t): (&mut [f64], &mut [f64], &[f64]) =
            (&mut self.s1, &mut self.z1, &self.dz1);
        for (part, mdu, is_g) in parts(n_g, nc, &hv.cor_m, &hv.cor_du) {
            let mdu = &mdu[..h];
            // Full scenario tiles whose f·v₁ wait in scr_x for the batched V Vᵀ.
            let mut batched = 0;
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                // (0) Step and the dots of the new iterate.
                let (mut ss, mut zz, mut sz) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                {
                    let sr = &mut rows_mut(s1_t, c0, h)[..h];
                    let zr = &mut rows_mut(z1_t, c0, h)[..h];
                    let dzr = &rows(dz1_t, c0, h)[..h];
                    let lanes = &mut self.lanes[..h];
                    for i in 0..h {
                        row_loop_barrier();
                        let (mut s, mut z) =
                            (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                        if step {
                            let dz = get_lanes::<L>(&dzr[i], c0);
                            for l in 0..L {
                                s[l] += alpha * (sg[l] * mdu[i]);
                                z[l] += alpha * dz[l];
                            }
                            set_lanes(&mut sr[i], c0, s);
                            set_lanes(&mut zr[i], c0, z);
                        }
                        let mut zs = [0.0f64; L];
                        for l in 0..L {
                            ss[l] += s[l] * s[l];
                            zz[l] += z[l] * z[l];
                            sz[l] += s[l] * z[l];
                            zs[l] = sg[l] * z[l];
                        }
                        add_lanes(&mut lanes[i], zs);
                    }
                }
                for l in 0..L {
                    gap_l[l] += sz[l];
                }
                self.ss[c0..c0 + L].copy_from_slice(&ss);
                self.zz[c0..c0 + L].copy_from_slice(&zz);
                // Scaling.
                let (s0t, z0t) = (tile::<L>(&self.s0, c0), tile::<L>(&self.z0, c0));
                let (mut v0t, mut betat, mut vcs, mut vcz) =
                    ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let mut okt = [true; L];
                for l in 0..L {
                    (v0t[l], betat[l], vcs[l], vcz[l], okt[l]) =
                        nt_coeffs(s0t[l], z0t[l], ss[l], zz[l], sz[l]);
                }
                ok &= okt.iter().all(|&x| x);
                self.v0[c0..c0 + L].copy_from_slice(&v0t);
                self.beta[c0..c0 + L].copy_from_slice(&betat);
                self.vcs[c0..c0 + L].copy_from_slice(&vcs);
                self.vcz[c0..c0 + L].copy_from_slice(&vcz);
                // (1) v₁ (kept in scr_v), ‖v₁‖², v₁ᵀz₁, p = v₁ᵀs₁.
                let sr = &rows(s1_t, c0, h)[..h];
                let zr = &rows(z1_t, c0, h)[..h];
                let scr_v = &mut self.scr_v[..h];
                let scr_x = &mut self.scr_x[batched * h..(batched + 1) * h];
                let (mut a, mut vz, mut p) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let v = v_row(&s, &z, &vcs, &vcz);
                    for l in 0..L {
                        a[l] += v[l] * v[l];
                        vz[l] += v[l] * z[l];
                        p[l] += v[l] * s[l];
                    }
                    set_lanes(&mut scr_v[i], c0, v);
                }
                // λ₀ = β(2v₀vᵀz − z₀), k5 = 2vᵀz; the Schur weight f = √κ/β; the predictor's
                // coefficients.
                let (mut k5, mut lam0, mut f) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let (rxt, bz0t) = (tile::<L>(&self.rx_t, c0), tile::<L>(&self.bz0, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    let vzf = v0t[l] * z0t[l] + vz[l];
                    lam0[l] = betat[l] * (2.0 * v0t[l] * vzf - z0t[l]);
                    k5[l] = 2.0 * vzf;
                    let b2 = 1.0 / (betat[l] * betat[l]);
                    let kappa = 8.0 * (1.0 + a[l]) / (1.0 + 8.0 * a[l] * (1.0 + a[l]));
                    f[l] = (kappa * b2).sqrt();
                    diag_l[l] += if is_g { b2 } else { 0.0 };
                    rc.set(
                        l,
                        rhs_coeffs(v0t[l], a[l], betat[l], sg[l], rxt[l], bz0t[l], p[l], 1.0),
                    );
                }
                store_rhs!(self, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                self.a[c0..c0 + L].copy_from_slice(&a);
                self.k5[c0..c0 + L].copy_from_slice(&k5);
                self.lam0[c0..c0 + L].copy_from_slice(&lam0);
                // (2) λ₁ and ‖λ₁‖²; f·v₁ into scr_x; the predictor's row sums.
                let lanes2 = &mut self.lanes2[..h];
                let mut ll = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let v = get_lanes::<L>(&scr_v[i], c0);
                    let (mut fv, mut x) = ([0.0f64; L], [0.0f64; L]);
                    for l in 0..L {
                        let lam = betat[l] * (k5[l] * v[l] + z[l]);
                        ll[l] += lam * lam;
                        fv[l] = f[l] * v[l];
                        x[l] = kv[l] * v[l] + kb[l] * s[l];
                    }
                    set_lanes(&mut scr_x[i], c0, fv);
                    add_lanes(&mut lanes2[i], x);
                }
                self.ll[c0..c0 + L].copy_from_slice(&ll);
                if is_g && L == LANES {
                    // (3) V Vᵀ: a full tile joins the batch, summed once it is full.
                    batched += 1;
                    if batched == VVT_BATCH {
                        vvt_batch(&self.scr_x, batched, h, &mut self.schur);
                        batched = 0;
                    }
                } else if is_g {
                    // (3) V Vᵀ of a partial tile, lower triangle, lane by lane (its columns in
                    // this batch slot of scr_x).
                    let schur = &mut self.schur[..h * h];
                    for i in 0..h {
                        let fi = get_lanes::<L>(&scr_x[i], c0);
                        let acc_row = &mut schur[i * h..i * h + i + 1];
                        for (acc, xj) in acc_row.iter_mut().zip(scr_x.iter()) {
                            row_loop_barrier();
                            let fj = get_lanes::<L>(xj, c0);
                            for l in 0..L {
                                acc[l] += fi[l] * fj[l];
                            }
                        }
                    }
                } else {
                    for l in 0..L {
                        let v: Vec<f64> = scr_v.iter().map(|r| r[(c0 + l) % LANES]).collect();
                        out.id_cones.push((betat[l], a[l], v));
                    }
                }
            });
            if batched > 0 {
                vvt_batch(&self.scr_x, batched, h, &mut self.schur);
            }
            if is_g {
                fold_lanes(&mut self.lanes, &mut out.acc_g);
                fold_lanes(&mut self.lanes2, &mut out.acc2_g);
            } else {
                fold_lanes(&mut self.lanes, &mut out.acc_i);
                fold_lanes(&mut self.lanes2, &mut out.acc2_i);
            }
        }
        out.schur = self.schur.iter().map(|x| x.iter().sum()).collect();
        out.diag = diag_l.iter().sum();
        out.gap += gap_l.iter().sum::<f64>();
        out.interior = ok;
        out
    }

    /// Corrector right-hand side: `bx = −r_x`, `bz = −r_z − Wξ` with
    /// `ξ = λ ⧵ (−λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe)` from the affine direction, and its
    /// [`rhs_coeffs`] and row sums. With `a₁ = W⁻¹ds`, `a₂ = W dz` (each `(scalar)·v₁ +
    /// (scalar)·ds₁`, resp. `dz₁`, rebuilt per row), per tile: (1) `a₁ᵀa₂, λ₁ᵀa₁, λ₁ᵀa₂` (with
    /// `v₁ᵀds₁, v₁ᵀdz₁` from the predictor's direction pass); (2) `ξ₁` (kept in `scr_x`) with
    /// `v₁ᵀξ₁`; (3) `bz₁ = −β(2(vᵀξ)v₁ + ξ₁)` (r₁ taken as 0) into `bz1`, with `p = v₁ᵀbz₁`;
    /// (4) the row sums `Σ σ ρ̄`.
    #[inline(always)]
    pub(super) fn corrector(&mut self, hv: &HVecs, sigma_mu: f64) -> Partial {
        let (h, nc) = (self.h, self.nc);
        let mut out = Partial::new(h);
        for c in 0..nc {
            self.rx_t[c] = -self.r_t[c];
        }
        let (s1_t, z1_t): (&[f64], &[f64]) = (&self.s1, &self.z1);
        let bz1_t: &mut [f64] = &mut self.bz1;
        let aff = &self.aff;
        for (part, mdu, is_g) in parts(self.n_g, nc, &hv.aff_m, &hv.aff_du) {
            let mdu = &mdu[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                let (vcs, vcz) = (tile::<L>(&self.vcs, c0), tile::<L>(&self.vcz, c0));
                let (beta, v0t, k5) = (
                    tile::<L>(&self.beta, c0),
                    tile::<L>(&self.v0, c0),
                    tile::<L>(&self.k5, c0),
                );
                let (ds0t, dz0t, kdz) = (
                    tile::<L>(&aff.ds0, c0),
                    tile::<L>(&aff.dz0, c0),
                    tile::<L>(&aff.kdz, c0),
                );
                let (vds, vdz) = (tile::<L>(&self.vds, c0), tile::<L>(&self.vdz, c0));
                let sr = &rows(s1_t, c0, h)[..h];
                let zr = &rows(z1_t, c0, h)[..h];
                // W⁻¹ds = (1/β)(2ṽ(ṽᵀds) − J ds): a₁₀ = (2v₀ṽᵀds − ds₀)/β, a₁₁ = (−2ṽᵀds v₁ + ds₁)/β.
                // W dz = β(2v(vᵀdz) − J dz):     a₂₀ = β(2v₀vᵀdz − dz₀),  a₂₁ = β(2vᵀdz v₁ + dz₁).
                // k1 = −2ṽᵀds (coefficient of v₁ in β·a₁₁), k2 = 2vᵀdz; heads a₁₀ (k3), a₂₀ (k4).
                let (mut k1, mut k2, mut k3, mut k4, mut ib, mut ib2) = (
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                );
                for l in 0..L {
                    let v0 = v0t[l];
                    let vty = v0 * ds0t[l] - vds[l];
                    let vy = v0 * dz0t[l] + vdz[l];
                    ib[l] = 1.0 / beta[l];
                    ib2[l] = 1.0 / (beta[l] * beta[l]);
                    k3[l] = (2.0 * v0 * vty - ds0t[l]) * ib[l];
                    k4[l] = beta[l] * (2.0 * v0 * vy - dz0t[l]);
                    k1[l] = -2.0 * vty;
                    k2[l] = 2.0 * vy;
                }
                // One row of v₁, λ₁, a₁₁, a₂₁ (the affine dz₁ rebuilt from kdz).
                let coef = CorrectorTile {
                    sg,
                    vcs,
                    vcz,
                    beta,
                    ib,
                    ib2,
                    k5,
                    kdz,
                    k1,
                    k2,
                };
                macro_rules! row {
                    ($i:expr) => {
                        coef.row(&sr[$i], &zr[$i], mdu[$i], c0)
                    };
                }
                // (1) a₁₁ᵀa₂₁, λ₁ᵀa₁₁, λ₁ᵀa₂₁.
                let (mut q12, mut l1, mut l2) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    row_loop_barrier();
                    let (_, lam, a1, a2) = row!(i);
                    for l in 0..L {
                        q12[l] += a1[l] * a2[l];
                        l1[l] += lam[l] * a1[l];
                        l2[l] += lam[l] * a2[l];
                    }
                }
                // r_s = −λ∘λ − a₁∘a₂ + σμe:
                //   r₀ = −(λ₀² + ‖λ₁‖²) − (a₁₀a₂₀ + a₁₁ᵀa₂₁) + σμ,  r₁ = −2λ₀λ₁ − a₁₀a₂₁ − a₂₀a₁₁;
                // ξ = λ ⧵ r_s: ξ₀ = (λ₀r₀ − λ₁ᵀr₁)/‖λ‖_J², ξ₁ = (r₁ − ξ₀λ₁)/λ₀.
                let (lam0, llt) = (tile::<L>(&self.lam0, c0), tile::<L>(&self.ll, c0));
                let (mut xi0, mut il0) = ([0.0f64; L], [0.0f64; L]);
                for l in 0..L {
                    let (l0, ll) = (lam0[l], llt[l]);
                    let r0 = -(l0 * l0 + ll) - (k3[l] * k4[l] + q12[l]) + sigma_mu;
                    let lr1 = -2.0 * l0 * ll - k3[l] * l2[l] - k4[l] * l1[l];
                    let nl = ll.sqrt();
                    let den = (l0 - nl) * (l0 + nl);
                    xi0[l] = (l0 * r0 - lr1) / den;
                    il0[l] = 1.0 / l0;
                }
                // (2) ξ₁ and v₁ᵀξ₁ (v₁, ξ₁ kept for (3), (4)).
                let (scr_v, scr_x) = (&mut self.scr_v[..h], &mut self.scr_x[..h]);
                let mut vxi = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (v, lam, a1, a2) = row!(i);
                    let mut xi = [0.0f64; L];
                    for l in 0..L {
                        let r1 = -2.0 * lam0[l] * lam[l] - k3[l] * a2[l] - k4[l] * a1[l];
                        xi[l] = (r1 - xi0[l] * lam[l]) * il0[l];
                        vxi[l] += v[l] * xi[l];
                    }
                    set_lanes(&mut scr_v[i], c0, v);
                    set_lanes(&mut scr_x[i], c0, xi);
                }
                // W ξ = β(2v(vᵀξ) − Jξ); bz = −r − Wξ, with k6 = 2vᵀξ.
                let (mut k6, mut bz0t) = ([0.0f64; L], [0.0f64; L]);
                let r0t = tile::<L>(&self.r0, c0);
                for l in 0..L {
                    let vy = v0t[l] * xi0[l] + vxi[l];
                    bz0t[l] = -r0t[l] - beta[l] * (2.0 * v0t[l] * vy - xi0[l]);
                    k6[l] = 2.0 * vy;
                }
                self.bz0[c0..c0 + L].copy_from_slice(&bz0t);
                // (3) bz₁ = −β(k6 v₁ + ξ₁) and p = v₁ᵀbz₁.
                let br = &mut rows_mut(bz1_t, c0, h)[..h];
                let mut p = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (v, xi) = (get_lanes::<L>(&scr_v[i], c0), get_lanes::<L>(&scr_x[i], c0));
                    let mut bz = [0.0f64; L];
                    for l in 0..L {
                        bz[l] = -beta[l] * (k6[l] * v[l] + xi[l]);
                        p[l] += v[l] * bz[l];
                    }
                    set_lanes(&mut br[i], c0, bz);
                }
                let (at, rxt) = (tile::<L>(&self.a, c0), tile::<L>(&self.rx_t, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    rc.set(
                        l,
                        rhs_coeffs(v0t[l], at[l], beta[l], sg[l], rxt[l], bz0t[l], p[l], 1.0),
                    );
                }
                store_rhs!(self, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                // (4) Row sums Σ σ ρ̄ = Σ (kv v₁ + kb bz₁).
                let lanes = &mut self.lanes[..h];
                for i in 0..h {
                    row_loop_barrier();
                    let (v, bz) = (get_lanes::<L>(&scr_v[i], c0), get_lanes::<L>(&br[i], c0));
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = kv[l] * v[l] + kb[l] * bz[l];
                    }
                    add_lanes(&mut lanes[i], x);
                }
            });
            fold_lanes(
                &mut self.lanes,
                if is_g { &mut out.acc_g } else { &mut out.acc_i },
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{
        affine_dz, get, interior_workspace, lcg, scaling_point, slack, slack_step, tiny_problem,
    };
    use super::super::{g_apply, Isa, Solve, Workspace};
    use super::*;
    use crate::mpc::structured::StructuredSettings;

    /// The fused passes equal the one-cone kernels of `soc` applied cone by cone: the
    /// scaling and the predictor's right-hand side of `Shard::top` (against `Shard::rhs` with
    /// `bz₁ = s₁`), `Shard::corrector`, and the step length of `Shard::direction`.
    #[test]
    fn fused_passes_match_the_cone_kernels() {
        for n_g in [4, 11, 16] {
            fused_passes_case(n_g);
        }
    }

    fn fused_passes_case(n_g: usize) {
        let pb = tiny_problem(false, n_g);
        let mut w = interior_workspace(&pb, 21);
        let (h, m, nc) = (pb.h, pb.h + 1, pb.n_cones());
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-11 * (1.0 + a.abs().max(b.abs()));
        let Workspace { g, shards } = &mut w;
        let sh = &mut shards[0];
        let top = sh.top(&g.hv, 0.0, false);
        assert!(top.interior);
        // The predictor's right-hand side fused into top equals the standalone pass.
        sh.bz1.copy_from_slice(&sh.s1);
        let (tau, kv) = (sh.tau.clone(), sh.kv.clone());
        let alone = sh.rhs(false);
        for (x, y) in [
            (&top.acc2_g, &alone.acc_g),
            (&top.acc2_i, &alone.acc_i),
            (&tau, &sh.tau),
            (&kv, &sh.kv),
        ] {
            for (a, b) in x.iter().zip(y.iter()) {
                assert!(close(*a, *b), "{a} vs {b}");
            }
        }
        // A random affine direction (du, ds₀, dz₀, kdz, box) and residual r₀.
        let mut sd = 22u64;
        for x in
            g.hv.aff_du
                .iter_mut()
                .chain(sh.aff.ds0.iter_mut())
                .chain(sh.aff.dz0.iter_mut())
                .chain(sh.aff.kdz.iter_mut())
                .chain(g.aff.ds_box.iter_mut())
                .chain(g.aff.dz_box.iter_mut())
                .chain(sh.r0.iter_mut())
        {
            *x = lcg(&mut sd);
        }
        g_apply(pb.g, &g.hv.aff_du.clone(), &mut g.hv.aff_m);
        for c in 0..nc {
            // v₁ᵀds₁, v₁ᵀdz₁ as the predictor's direction pass leaves them.
            let (v, ds, dz) = (
                scaling_point(sh, c),
                slack_step(sh, &sh.aff, &g.hv.aff_du, &g.hv.aff_m, c),
                affine_dz(sh, &g.hv, c),
            );
            sh.vds[c] = soc::dot(&v[1..], &ds[1..]);
            sh.vdz[c] = soc::dot(&v[1..], &dz[1..]);
        }
        let sigma_mu = 0.37;
        let corr = sh.corrector(&g.hv, sigma_mu);
        let mut zs: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for c in 0..nc {
            let (s, z) = (slack(sh, c), get(&sh.z0, &sh.z1, nc, c));
            let mut v = vec![0.0; m];
            let beta = soc::nt_scaling(&s, &z, &mut v).expect("interior");
            assert!(close(beta, sh.beta[c]));
            let vv = scaling_point(sh, c);
            let mut lam = vec![0.0; m];
            soc::w_apply(beta, &v, &z, &mut lam);
            assert!(close(lam[0], sh.lam0[c]));
            assert!(close(soc::dot(&lam[1..], &lam[1..]), sh.ll[c]));
            for i in 0..m {
                assert!(close(v[i], vv[i]), "cone {c} v[{i}]: {} vs {}", v[i], vv[i]);
            }
            let ds = slack_step(sh, &sh.aff, &g.hv.aff_du, &g.hv.aff_m, c);
            let dz = affine_dz(sh, &g.hv, c);
            let (mut a1, mut a2, mut jp, mut ll, mut xi, mut wxi) = (
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
            );
            soc::winv_apply(beta, &v, &ds, &mut a1);
            soc::w_apply(beta, &v, &dz, &mut a2);
            soc::jordan_prod(&a1, &a2, &mut jp);
            soc::jordan_prod(&lam, &lam, &mut ll);
            for i in 0..m {
                ll[i] = -ll[i] - jp[i];
            }
            ll[0] += sigma_mu;
            soc::jordan_div(&lam, &ll, &mut xi);
            soc::w_apply(beta, &v, &xi, &mut wxi);
            let mut r = vec![0.0; m]; // r₁ taken as 0 by the method (see Shard)
            r[0] = sh.r0[c];
            let bz = get(&sh.bz0, &sh.bz1, nc, c);
            for i in 0..m {
                assert!(
                    close(bz[i], -r[i] - wxi[i]),
                    "cone {c} entry {i}: {} vs {}",
                    bz[i],
                    -r[i] - wxi[i]
                );
            }
            zs.push((s, z));
        }
        // The corrector's Newton direction and its step length against soc::max_step.
        let st = StructuredSettings::default();
        let mut solve = Solve {
            pb: &pb,
            settings: &st,
            g,
            local: &mut shards[..],
            helper: None,
            isa: Isa::Generic,
            top_failed: false,
            deadline: None,
        };
        let mut top = top;
        solve.keep_schur(&mut top);
        solve.g.take_row_sums(pb.g, &corr.acc_g, &corr.acc_i);
        let super::super::newton::Factored::Done(red) = solve.factor() else {
            panic!("factor")
        };
        assert!(solve.solve_reduced(&red, System::Corrector, false));
        let (alpha, _) = solve
            .direction(System::Corrector, false)
            .expect("direction");
        let (g, sh) = (&*solve.g, &solve.local[0]);
        let mut alpha_ref = f64::INFINITY;
        for (c, (s, z)) in zs.iter().enumerate() {
            let ds = slack_step(sh, &sh.cor, &g.hv.cor_du, &g.hv.cor_m, c);
            let dz = get(&sh.cor.dz0, &sh.dz1, nc, c);
            alpha_ref = alpha_ref
                .min(soc::max_step(s, &ds))
                .min(soc::max_step(z, &dz));
        }
        for i in 0..2 * h {
            if g.cor.ds_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-g.s_box[i] / g.cor.ds_box[i]);
            }
            if g.cor.dz_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-g.z_box[i] / g.cor.dz_box[i]);
            }
        }
        assert!(close(alpha, alpha_ref), "{alpha} vs {alpha_ref}");
    }
}
