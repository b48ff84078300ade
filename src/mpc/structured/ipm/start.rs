//! Where the iteration starts.
//!
//! [`Solve::initial_point`] is the default start of CVXOPT's `coneqp` (see the module docs of
//! `ipm`): the Newton system with `W = I` solved for `(x, ẑ)`, `ŝ = −ẑ`, both shifted into
//! the interior. The problem is always strictly feasible, so this start needs no homogeneous
//! embedding (hard level rows reach the IPM only when they leave room for a plan: the planner
//! softens them otherwise). The level rows take no part in that solve; they join it centred
//! (`LevelState::centred_start`). [`Solve::warm_primal`] replaces its primal part by a given plan (`Ipm::run_from`),
//! keeping the default duals: `StructuredBackend` warm-starts that way from the previous step's
//! plan shifted by one step (measured in `structured`'s module docs, "Warm start").

use super::shard::{Job, System};
use super::{g_apply, Solve};

impl Solve<'_> {
    /// Initial point: solve the system with W = I for (x, ẑ), set ŝ = −ẑ, then shift both
    /// into the interior by (1 + max violation)·e.
    #[inline(always)]
    pub(super) fn initial_point(&mut self) -> bool {
        let (h, pb) = (self.pb.h, self.pb);
        {
            let w = &mut *self.g;
            w.s_box.fill(1.0);
            w.z_box.fill(1.0);
            w.lam_box.fill(1.0);
            // The rows join after the start of the problem without them (`centred_start`).
            w.lv.on = false;
        }
        let mut part = self.each(Job::Identity);
        if part.failed {
            return false;
        }
        self.keep_schur(&mut part);
        let super::newton::Factored::Done(red) = self.factor() else {
            return false;
        };
        {
            let w = &mut *self.g;
            for i in 0..h {
                w.rx_u[i] = -pb.q[i];
                w.bz_box[i] = pb.hi[i];
                w.bz_box[h + i] = -pb.lo[i];
                w.r_box[i] = 0.0;
                w.r_box[h + i] = 0.0;
            }
        }
        let part = self.each(Job::InitRhs);
        if part.failed {
            return false;
        }
        self.g.take_row_sums(pb.g, &part.acc_g, &part.acc_i);
        if !self.solve_reduced(&red, System::Corrector, false) {
            return false;
        }
        // Writes ẑ₁ into dz1 (the step length is meaningless here).
        if self.direction(System::Corrector, false).is_none() {
            return false;
        }
        {
            let w = &mut *self.g;
            w.hv.u.copy_from_slice(&w.hv.cor_du);
            g_apply(pb.g, &w.hv.u.clone(), &mut w.hv.gu);
        }
        // ŝ = −ẑ (its tails stored as d + σ M u, which ŝ₁ equals); z = ẑ.
        let part = self.each(Job::InitViol);
        if part.failed || !part.interior {
            return false;
        }
        let (mut viol_s, mut viol_z) = (part.viol_s, part.viol_z);
        let w = &mut *self.g;
        let dz_box = &w.cor.dz_box;
        for i in 0..2 * h {
            viol_s = viol_s.max(dz_box[i]);
            viol_z = viol_z.max(-dz_box[i]);
        }
        let shift_s = if viol_s >= 0.0 { 1.0 + viol_s } else { 0.0 };
        let shift_z = if viol_z >= 0.0 { 1.0 + viol_z } else { 0.0 };
        for i in 0..2 * h {
            w.s_box[i] = -dz_box[i] + shift_s;
            w.z_box[i] = dz_box[i] + shift_z;
        }
        if let Some(rows) = &pb.level {
            // Centred at the box's mean complementarity (scales 1e-3 to 10 of it measured: no
            // better on average over K = 1..2000).
            let mu0 = (0..2 * h).map(|i| w.s_box[i] * w.z_box[i]).sum::<f64>() / (2 * h) as f64;
            w.lv.centred_start(rows, &w.hv.gu, mu0);
        }
        let finite =
            w.hv.u.iter().all(|x| x.is_finite()) && shift_s.is_finite() && shift_z.is_finite();
        let part = self.each(Job::InitShift { shift_s, shift_z });
        finite && !part.failed
    }

    /// Replaces the primal part of the default initial point by a given `u` (scaled): u is
    /// pulled 1 % of the box width inside the bounds, `t_c = ‖d_c + σ_c M_c u‖ + 1` and the
    /// slacks are `s = b − Ax` (primal feasible and interior); the duals keep the default
    /// start.
    #[inline(always)]
    pub(super) fn warm_primal(&mut self, u_start: &[f64]) -> bool {
        let (h, pb) = (self.pb.h, self.pb);
        {
            let w = &mut *self.g;
            for i in 0..h {
                let margin = 0.01 * (pb.hi[i] - pb.lo[i]);
                w.hv.u[i] = u_start[i].clamp(pb.lo[i] + margin, pb.hi[i] - margin);
                w.s_box[i] = pb.hi[i] - w.hv.u[i];
                w.s_box[h + i] = w.hv.u[i] - pb.lo[i];
            }
            g_apply(pb.g, &w.hv.u.clone(), &mut w.hv.gu);
            if let Some(rows) = &pb.level {
                let mu0 = w.lv.mu0;
                w.lv.centred_start(rows, &w.hv.gu, mu0);
            }
        }
        // The slack tails follow u (d + σ M u); the heads t_c = ‖tail‖ + 1.
        !self.each(Job::WarmSlack).failed
    }
}
