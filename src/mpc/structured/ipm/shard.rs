//! What is stored per cone, in shards, and the jobs a pass over a shard runs.
//!
//! A [`Shard`] is a contiguous, tile-aligned range of cones with everything stored per cone
//! (its docs say what is stored and what is rebuilt per row, and why). A pass over the cones is
//! a [`Job`], run on every shard by `Solve::each` through [`Shard::run`]; it reads the
//! H-vectors shared by all cones ([`HVecs`], copied to the helper thread with every job) and
//! returns the shard's share of the pass's reductions ([`Partial`]), merged over the shards in
//! a fixed order. The small jobs (the initial point's, the warm start's, the drift) are here;
//! the four passes of an iteration are in `passes`.

use super::lanes::{
    get_lanes, parts, row_loop_barrier, rows, rows_mut, set_lanes, tail_base, tail_len, tile,
    tiles, LANES, VVT_BATCH,
};
use super::{reset_all, ScaledProblem};

/// Which Newton system a direction pass serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum System {
    /// The affine (predictor) direction: `bz₁ = s₁`, `dz₁` not stored (rebuilt from `kdz`).
    Predictor,
    /// The combined direction and the initial point: `bz₁` in `bz1`, `dz₁` written to `dz1`.
    Corrector,
}

/// The per-cone scalars of one Newton direction in a shard: `dt, dz₀, ds₀`, and `kdz`, which
/// with `du` determines the tails (`dz₁ = (−σ M du − bz₁)/β² + kdz·v₁`, `ds₁ = σ M du`).
#[derive(Debug, Clone, Default)]
pub(super) struct DirCones {
    pub(super) dt: Vec<f64>,
    pub(super) dz0: Vec<f64>,
    pub(super) ds0: Vec<f64>,
    pub(super) kdz: Vec<f64>,
}

/// The H-vectors the shard passes read (`G x` and `x` for the two maps), copied to the
/// helper thread with every job.
#[derive(Debug, Clone, Default)]
pub(super) struct HVecs {
    pub(super) u: Vec<f64>,
    pub(super) gu: Vec<f64>,
    pub(super) aff_du: Vec<f64>,
    pub(super) aff_m: Vec<f64>,
    pub(super) cor_du: Vec<f64>,
    pub(super) cor_m: Vec<f64>,
    // a refinement step's correction (or the whole du of a first solve) and its G·
    pub(super) dud: Vec<f64>,
    pub(super) md: Vec<f64>,
}

impl HVecs {
    /// `(du, G du)` of a direction.
    pub(super) fn dir(&self, sys: System) -> (&[f64], &[f64]) {
        match sys {
            System::Predictor => (&self.aff_du, &self.aff_m),
            System::Corrector => (&self.cor_du, &self.cor_m),
        }
    }
}

/// A contiguous, tile-aligned range of cones with everything stored per cone.
///
/// # What is stored per cone, and what is rebuilt
///
/// Only four tail matrices (`H` values per cone) are stored besides the data `d₁`: the
/// iterate `s₁, z₁`, the corrector's right-hand side `bz₁` and its direction `dz₁`. Every other
/// cone vector of an iteration is a combination of these and of H-vectors shared by all cones,
/// and is rebuilt row by row where it is used, from per-cone scalars:
///
/// - the NT scaling point `v₁ = vcs·s₁ − vcz·z₁` and `λ₁ = β(k5·v₁ + z₁)`;
/// - slack directions `ds₁ = σ M du` (`M du` is `G du` for the scenario cones, `du` for the
///   demand cone), from the primal row with `r₁ = 0`;
/// - the affine direction `dz₁ = (−σ M du − s₁)/β² + kdz·v₁` (its right-hand side is `bz₁ = s₁`).
///
/// An iteration then reads the tails in four fused passes (`Shard::top`,
/// `Shard::direction` twice, `Shard::corrector`, in `passes`) instead of about fifty passes
/// over nine stored tail matrices, one per vector operation. The arithmetic of each rebuilt row
/// is the formula that would produce the stored vector.
///
/// The tails of `s` are stored and updated by `α ds₁`: rebuilding them as `d + σ M u` was
/// measured to fail near a cone's apex (the demand cone at `u = w` on a K = 1 instance),
/// where the sum cancels and loses the relative accuracy the stored iterate keeps. The
/// directions take `r₁ = s₁ − d − σ M u` as 0, so rounding drift in `s₁` is not corrected;
/// `Shard::drift` measures it into the primal residual whenever the other stopping criteria
/// hold, so a drift that grew would show as a solve that does not converge (and the caller
/// falls back to Clarabel), never as a wrong plan.
///
/// # Layout (tiles of cones)
///
/// A cone vector `x_c = (x_{c,0}, x_{c,1}) ∈ R × R^H` is stored as a head array `x0[c]`
/// and a tail matrix in tiles: `LANES` adjacent cones form a tile whose `H` rows of `LANES`
/// values are stored back to back (`tail_base`; the last tile is padded with zeros). Every
/// per-cone operation is then a loop over a tile's lanes, which the compiler vectorises, with
/// per-cone dot products accumulated in registers over the rows. The row loops of a pass run
/// back to back on one tile, which stays in L1 between them.
#[derive(Debug, Clone, Default)]
pub(super) struct Shard {
    pub(super) h: usize,
    /// Cones of the shard, of which the first `n_g` map by `G`.
    pub(super) nc: usize,
    pub(super) n_g: usize,
    /// Global index of the first cone.
    pub(super) first: usize,
    pub(super) sigma: Vec<f64>,
    pub(super) weight: Vec<f64>,
    // tails: data, iterate, the corrector's bz₁ and dz₁
    pub(super) d1: Vec<f64>,
    pub(super) s1: Vec<f64>,
    pub(super) z1: Vec<f64>,
    pub(super) bz1: Vec<f64>,
    pub(super) dz1: Vec<f64>,
    // heads of the iterate
    pub(super) t: Vec<f64>,
    pub(super) s0: Vec<f64>,
    pub(super) z0: Vec<f64>,
    // NT scaling W_c = β_c(2v_cv_cᵀ − J): v₁ = vcs·s₁ − vcz·z₁, a = ‖v₁‖², λ = W z with
    // λ₁ = β(k5·v₁ + z₁); ss, zz = ‖s₁‖², ‖z₁‖²; ll = ‖λ₁‖²
    pub(super) beta: Vec<f64>,
    pub(super) v0: Vec<f64>,
    pub(super) vcs: Vec<f64>,
    pub(super) vcz: Vec<f64>,
    pub(super) a: Vec<f64>,
    pub(super) k5: Vec<f64>,
    pub(super) lam0: Vec<f64>,
    pub(super) ss: Vec<f64>,
    pub(super) zz: Vec<f64>,
    pub(super) ll: Vec<f64>,
    // residuals of the heads
    pub(super) r_t: Vec<f64>,
    pub(super) r0: Vec<f64>,
    // right-hand side of a Newton system (bx_t, bz₀; bz₁ in bz1 or s1) and its elimination
    // coefficients (`rhs_coeffs`); rt_ref: the dual row error of the t part
    pub(super) rx_t: Vec<f64>,
    pub(super) bz0: Vec<f64>,
    pub(super) p: Vec<f64>,
    pub(super) tau: Vec<f64>,
    pub(super) eta_h: Vec<f64>,
    pub(super) h0: Vec<f64>,
    pub(super) kb: Vec<f64>,
    pub(super) kv: Vec<f64>,
    pub(super) rt_ref: Vec<f64>,
    // v₁ᵀds₁, v₁ᵀdz₁ of the affine direction (for the corrector)
    pub(super) vds: Vec<f64>,
    pub(super) vdz: Vec<f64>,
    pub(super) aff: DirCones,
    pub(super) cor: DirCones,
    // per-row lane accumulators (H rows), a tile's rebuilt rows (scr_x: `VVT_BATCH` tiles of
    // H rows, the top pass's batch of f·v₁ for V Vᵀ), lane sums of V Vᵀ (H × H)
    pub(super) lanes: Vec<[f64; LANES]>,
    pub(super) lanes2: Vec<[f64; LANES]>,
    pub(super) scr_v: Vec<[f64; LANES]>,
    pub(super) scr_x: Vec<[f64; LANES]>,
    pub(super) schur: Vec<[f64; LANES]>,
}

/// A shard's share of the reductions of one pass (summed, or min/max-ed, over the shards).
#[derive(Debug, Clone, Default)]
pub(super) struct Partial {
    /// Row sums of the scenario cones (before `gLᵀ`) and of the identity-map cones.
    pub(super) acc_g: Vec<f64>,
    pub(super) acc_i: Vec<f64>,
    /// `top`: the predictor's row sums.
    pub(super) acc2_g: Vec<f64>,
    pub(super) acc2_i: Vec<f64>,
    /// `top`: lane sums of `V Vᵀ` (lower triangle, `i·H + j`), `Σ 1/β²` of the scenario cones,
    /// and the identity-map cones' `(β, ‖v₁‖², v₁)`.
    pub(super) schur: Vec<f64>,
    pub(super) diag: f64,
    pub(super) id_cones: Vec<(f64, f64, Vec<f64>)>,
    pub(super) gap: f64,
    pub(super) pcost: f64,
    pub(super) pinf: f64,
    pub(super) dinf: f64,
    pub(super) cnorm: f64,
    pub(super) interior: bool,
    /// `direction`: largest step; dual row error of the heads.
    pub(super) alpha: f64,
    pub(super) err: f64,
    /// `drift`, `init_viol`.
    pub(super) drift: f64,
    pub(super) viol_s: f64,
    pub(super) viol_z: f64,
    /// The helper thread panicked while running the job.
    pub(super) failed: bool,
}

impl Partial {
    pub(super) fn new(h: usize) -> Self {
        Partial {
            acc_g: vec![0.0; h],
            acc_i: vec![0.0; h],
            interior: true,
            alpha: f64::INFINITY,
            viol_s: f64::NEG_INFINITY,
            viol_z: f64::NEG_INFINITY,
            ..Partial::default()
        }
    }

    /// Combines two shards' parts.
    pub(super) fn merge(mut self, o: Partial) -> Partial {
        let add = |x: &mut Vec<f64>, y: &[f64]| {
            if x.len() < y.len() {
                x.resize(y.len(), 0.0);
            }
            for (a, b) in x.iter_mut().zip(y) {
                *a += b;
            }
        };
        add(&mut self.acc_g, &o.acc_g);
        add(&mut self.acc_i, &o.acc_i);
        add(&mut self.acc2_g, &o.acc2_g);
        add(&mut self.acc2_i, &o.acc2_i);
        add(&mut self.schur, &o.schur);
        self.diag += o.diag;
        self.id_cones.extend(o.id_cones);
        self.gap += o.gap;
        self.pcost += o.pcost;
        self.pinf = self.pinf.max(o.pinf);
        self.dinf = self.dinf.max(o.dinf);
        self.cnorm = self.cnorm.max(o.cnorm);
        self.interior &= o.interior;
        self.alpha = self.alpha.min(o.alpha);
        self.err = self.err.max(o.err);
        self.drift = self.drift.max(o.drift);
        self.viol_s = self.viol_s.max(o.viol_s);
        self.viol_z = self.viol_z.max(o.viol_z);
        self.failed |= o.failed;
        self
    }
}

/// A pass over the cones of every shard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Job {
    /// The identity scaling (initial point).
    Identity,
    /// The initial point's right-hand side `bx_t = −a`, `bz = (0, d)`, and its elimination.
    InitRhs,
    /// After the initial solve: the slack tails `d + σ M u` and the violations of `ŝ = −ẑ`.
    InitViol,
    /// The initial point's shift into the interior.
    InitShift { shift_s: f64, shift_z: f64 },
    /// A warm start's slack tails and heads.
    WarmSlack,
    /// The standalone right-hand side pass (`refine`: of a dual row error).
    Rhs { refine: bool },
    /// Back substitution and step length.
    Direction { sys: System, refine: bool },
    /// Step (if `step`), residuals, scaling, predictor right-hand side, Schur complement.
    Top { alpha: f64, step: bool },
    /// The corrector's right-hand side.
    Corrector { sigma_mu: f64 },
    /// Rounding drift of the slack tails.
    Drift,
    /// Ends the helper thread.
    Exit,
}

impl Shard {
    pub(super) fn resize(&mut self, pb: &ScaledProblem, first: usize, nc: usize) {
        let h = pb.h;
        self.h = h;
        self.nc = nc;
        self.first = first;
        self.n_g = pb.n_g.saturating_sub(first).min(nc);
        reset_all(
            [
                &mut self.d1,
                &mut self.s1,
                &mut self.z1,
                &mut self.bz1,
                &mut self.dz1,
            ],
            tail_len(h, nc),
            0.0,
        );
        reset_all(
            [
                &mut self.t,
                &mut self.s0,
                &mut self.z0,
                &mut self.beta,
                &mut self.v0,
                &mut self.vcs,
                &mut self.vcz,
                &mut self.a,
                &mut self.k5,
                &mut self.lam0,
                &mut self.ss,
                &mut self.zz,
                &mut self.ll,
                &mut self.r_t,
                &mut self.r0,
                &mut self.rx_t,
                &mut self.bz0,
                &mut self.p,
                &mut self.tau,
                &mut self.eta_h,
                &mut self.h0,
                &mut self.kb,
                &mut self.kv,
                &mut self.rt_ref,
                &mut self.vds,
                &mut self.vdz,
                &mut self.aff.dt,
                &mut self.aff.dz0,
                &mut self.aff.ds0,
                &mut self.aff.kdz,
                &mut self.cor.dt,
                &mut self.cor.dz0,
                &mut self.cor.ds0,
                &mut self.cor.kdz,
            ],
            nc,
            0.0,
        );
        reset_all(
            [&mut self.lanes, &mut self.lanes2, &mut self.scr_v],
            h,
            [0.0; LANES],
        );
        reset_all([&mut self.scr_x], VVT_BATCH * h, [0.0; LANES]);
        reset_all([&mut self.schur], h * h, [0.0; LANES]);
    }

    /// Copies the problem's per-cone data of this shard (σ, a, and `d` into the tail layout).
    pub(super) fn load(&mut self, pb: &ScaledProblem) {
        let h = pb.h;
        let range = self.first..self.first + self.nc;
        self.sigma.clear();
        self.sigma.extend_from_slice(&pb.sigma[range.clone()]);
        self.weight.clear();
        self.weight.extend_from_slice(&pb.weight[range.clone()]);
        for (lc, c) in range.enumerate() {
            let d = &pb.d[c * h..(c + 1) * h];
            let base = tail_base(lc, h);
            for (i, x) in d.iter().enumerate() {
                self.d1[base + i * LANES] = *x;
            }
        }
    }

    /// Runs one job on this shard.
    #[inline(always)]
    pub(super) fn run(&mut self, hv: &HVecs, job: Job) -> Partial {
        // A pass cut short (a caught panic) may have left partial row sums.
        for acc in self.lanes.iter_mut().chain(self.lanes2.iter_mut()) {
            *acc = [0.0; LANES];
        }
        match job {
            Job::Identity => {
                // v₁ = vcs·s₁ − vcz·z₁ must vanish: the tails may still hold a failed previous
                // solve's non-finite values (0·NaN is NaN), and the initial point rewrites
                // both anyway.
                self.s1.fill(0.0);
                self.z1.fill(0.0);
                self.beta.fill(1.0);
                self.a.fill(0.0);
                self.v0.fill(1.0);
                self.vcs.fill(0.0);
                self.vcz.fill(0.0);
                let mut out = Partial::new(self.h);
                out.diag = self.n_g as f64;
                for _ in self.n_g..self.nc {
                    out.id_cones.push((1.0, 0.0, vec![0.0; self.h]));
                }
                out
            }
            Job::InitRhs => {
                for c in 0..self.nc {
                    self.rx_t[c] = -self.weight[c];
                }
                self.bz0.fill(0.0);
                self.r0.fill(0.0);
                self.bz1.copy_from_slice(&self.d1);
                self.rhs(false)
            }
            Job::InitViol => {
                self.slack_tails(hv);
                let mut out = Partial::new(self.h);
                for c in 0..self.nc {
                    let n1 = self.ss[c].sqrt();
                    out.viol_s = out.viol_s.max(n1 + self.cor.dz0[c]); // −ŝ₀ + ‖ŝ₁‖, ŝ = −ẑ
                    out.viol_z = out.viol_z.max(n1 - self.cor.dz0[c]);
                }
                out.interior = self.cor.dz0.iter().chain(&self.dz1).all(|x| x.is_finite());
                out
            }
            Job::InitShift { shift_s, shift_z } => {
                for c in 0..self.nc {
                    self.s0[c] = -self.cor.dz0[c] + shift_s;
                    self.z0[c] = self.cor.dz0[c] + shift_z;
                    self.t[c] = self.cor.dt[c];
                }
                self.z1.copy_from_slice(&self.dz1);
                Partial::new(self.h)
            }
            Job::WarmSlack => {
                self.slack_tails(hv);
                for c in 0..self.nc {
                    let t = self.ss[c].sqrt() + 1.0;
                    self.s0[c] = t;
                    self.t[c] = t;
                }
                Partial::new(self.h)
            }
            Job::Rhs { refine } => self.rhs(refine),
            Job::Direction { sys, refine } => self.direction(hv, sys, refine),
            Job::Top { alpha, step } => self.top(hv, alpha, step),
            Job::Corrector { sigma_mu } => self.corrector(hv, sigma_mu),
            Job::Drift => self.drift(hv),
            Job::Exit => Partial::new(self.h),
        }
    }

    /// Puts the slack tails on their affine set at the current u, `s_{c,1} = d_c + σ_c M_c u`,
    /// with `‖s_{c,1}‖²` into `ss`.
    #[inline(always)]
    pub(super) fn slack_tails(&mut self, hv: &HVecs) {
        let (h, nc) = (self.h, self.nc);
        let (s1_t, d1_t): (&mut [f64], &[f64]) = (&mut self.s1, &self.d1);
        for (part, m, _) in parts(self.n_g, nc, &hv.gu, &hv.u) {
            let m = &m[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                let (sr, dr) = (&mut rows_mut(s1_t, c0, h)[..h], &rows(d1_t, c0, h)[..h]);
                let mut ss = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let d = get_lanes::<L>(&dr[i], c0);
                    let mut s = [0.0f64; L];
                    for l in 0..L {
                        s[l] = d[l] + sg[l] * m[i];
                        ss[l] += s[l] * s[l];
                    }
                    set_lanes(&mut sr[i], c0, s);
                }
                self.ss[c0..c0 + L].copy_from_slice(&ss);
            });
        }
    }

    /// Rounding drift of the slack tails, `max |s₁ − (d + σ M u)|` (one pass over `s₁, d₁`);
    /// the directions take it as 0 (see [`Shard`]).
    #[inline(always)]
    fn drift(&mut self, hv: &HVecs) -> Partial {
        let h = self.h;
        let mut pinf_l = [0.0f64; LANES];
        let (s1_t, d1_t): (&[f64], &[f64]) = (&self.s1, &self.d1);
        for (part, m, _) in parts(self.n_g, self.nc, &hv.gu, &hv.u) {
            let m = &m[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                let (sr, dr) = (&rows(s1_t, c0, h)[..h], &rows(d1_t, c0, h)[..h]);
                for i in 0..h {
                    row_loop_barrier();
                    let (s, d) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&dr[i], c0));
                    for l in 0..L {
                        pinf_l[l] = pinf_l[l].max((s[l] - (d[l] + sg[l] * m[i])).abs());
                    }
                }
            });
        }
        let mut out = Partial::new(h);
        out.drift = pinf_l.iter().fold(0.0f64, |a, &x| a.max(x));
        out
    }
}
